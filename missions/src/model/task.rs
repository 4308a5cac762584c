//! The tasks of the unified list, as data: each task's kind with its checked parameters.
//! What a task does each tick is in `crate::tasks`.

use nalgebra::{Isometry3, Vector3};

use crate::model::kinds::{SaturationNorm, TaskKind};

/// Which part of a pose a task controls.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PosePart {
    /// Position and orientation (6 rows).
    Both,
    /// The position of the frame origin (3 rows).
    Position,
    /// The orientation (3 rows).
    Orientation,
}

/// When a pose-like goal counts as reached.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Metres.
    pub position: f64,
    /// Radians.
    pub angle: f64,
}

/// Where a heading task points the vehicle's x axis (horizontally).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HeadingTarget {
    /// Toward a point (the nodule), including the turn of the direction as the vehicle
    /// translates (see [`crate::tasks::heading_jacobian`]).
    Point(Vector3<f64>),
    /// Along a fixed yaw (rad).
    Yaw(f64),
}

/// A task's parameters, by kind.
///
/// Common fields: `gain` (1/s) scales the error into the reference rate; `saturation`
/// bounds each reference entry (or the norm of each 3-vector) in the task's rate units (m/s,
/// rad/s; infinite when unset); `tolerance` says when the goal counts as reached.
#[derive(Clone, Debug, PartialEq)]
pub enum Kind {
    /// Per joint: activation `Decreasing(qmin, qmin + buffer) + Increasing(qmax - buffer, qmax)`;
    /// reference `gain ((qmin + buffer) - q)` in the lower half, `gain ((qmax - buffer) - q)`
    /// in the upper, each saturated.
    JointLimits {
        /// Width of the band inside each limit where the task engages (rad).
        buffer: f64,
        /// Reference gain (1/s).
        gain: f64,
        /// Largest reference joint rate (rad/s).
        saturation: f64,
    },
    /// Tool pose toward `goal`: `xdot = gain [ang; lin]`, each 3-vector saturated.
    ToolPose {
        /// Goal pose of the tool (world).
        goal: Isometry3<f64>,
        /// Position, orientation or both.
        part: PosePart,
        /// Reference gain (1/s).
        gain: f64,
        /// Largest norm of each reference 3-vector (m/s, rad/s).
        saturation: f64,
        /// The norm `saturation` bounds.
        norm: SaturationNorm,
        /// When the goal counts as reached.
        tolerance: Tolerance,
    },
    /// Tool (or vehicle) altitude kept above `min`: activation `Decreasing(min, min + band)`,
    /// reference `gain (target - altitude)`.
    MinAltitude {
        /// The vehicle's altitude above the seabed (else the tool's above the table).
        vehicle: bool,
        /// Least altitude (m).
        min: f64,
        /// Width of the activation band above `min` (m).
        band: f64,
        /// Altitude the reference pulls toward (m; `min + band` unless set).
        target: f64,
        /// Reference gain (1/s).
        gain: f64,
        /// Largest reference rate (m/s).
        saturation: f64,
    },
    /// Vehicle z toward world z: activation `Increasing(a0, a1)` of the angle `theta`,
    /// `J = n^T [0 0 wRv]`, reference `-gain theta`.
    HorizontalAttitude {
        /// `[a0, a1]`: the tilt (rad) over which the task engages.
        activation: [f64; 2],
        /// Reference gain (1/s).
        gain: f64,
        /// Largest reference rate (rad/s).
        saturation: f64,
    },
    /// Vehicle x axis toward a horizontal direction (misalignment `rho = theta n`), reference
    /// `-gain rho`; activation `Increasing(a0, a1)` of `theta`, or 1.
    Heading {
        /// The point or yaw to face.
        target: HeadingTarget,
        /// `[a0, a1]`: the misalignment (rad) over which the task engages; always active
        /// when unset.
        activation: Option<[f64; 2]>,
        /// Reference gain (1/s).
        gain: f64,
        /// Largest norm of the reference (rad/s).
        saturation: f64,
        /// Misalignment below which the heading counts as reached (rad).
        angle_tolerance: f64,
    },
    /// Horizontal distance from the arm base to `point` kept below `target`: activation
    /// `Increasing(target - band, target)`, reference `gain ((target - band) d1/|d1| - d1)`.
    DistanceToNodule {
        /// The nodule (world, m).
        point: Vector3<f64>,
        /// Largest horizontal distance (m).
        target: f64,
        /// Width of the activation band below `target` (m).
        band: f64,
        /// Reference gain (1/s).
        gain: f64,
        /// Largest norm of the reference (m/s).
        saturation: f64,
    },
    /// Vehicle altitude toward `target`: reference `-gain (altitude - target)`.
    Altitude {
        /// Altitude above the seabed (m).
        target: f64,
        /// Reference gain (1/s).
        gain: f64,
        /// Largest reference rate (m/s).
        saturation: f64,
        /// Altitude error below which the goal counts as reached (m).
        tolerance: f64,
    },
    /// Vehicle position or orientation toward `goal`.
    VehiclePose {
        /// Goal pose of the vehicle frame (world).
        goal: Isometry3<f64>,
        /// Position or orientation (`Both` acts as position).
        part: PosePart,
        /// Reference gain (1/s).
        gain: f64,
        /// Largest norm of the reference (m/s or rad/s).
        saturation: f64,
        /// When the goal counts as reached.
        tolerance: Tolerance,
    },
    /// Vehicle at rest: `J = [0 I6]`, reference 0.
    VehicleNullVelocity,
    /// Arm manipulability `mu = sqrt(det(J J^T))` kept above `min`: activation
    /// `Decreasing(min, min + band)`, reference `gain (min + band - mu)`.
    Manipulability {
        /// Least manipulability.
        min: f64,
        /// Width of the activation band above `min`.
        band: f64,
        /// Reference gain (1/s).
        gain: f64,
    },
    /// Grasped object toward `goal` (from this arm's object Jacobian). Its reference is the
    /// arm's wish `xref` in cooperative actions.
    ObjectMotion {
        /// Goal pose of the object centre (world).
        goal: Isometry3<f64>,
        /// Reference gain (1/s).
        gain: f64,
        /// Largest norm of each reference 3-vector (m/s, rad/s).
        saturation: f64,
        /// The norm `saturation` bounds.
        norm: SaturationNorm,
        /// When the goal counts as reached.
        tolerance: Tolerance,
    },
    /// Both arms move the object alike: `J = [J_o,a  -J_o,b]`, reference
    /// `stress_gain [ang; lin]` from a's implied object pose to b's (0 by default); `J` and
    /// the reference are multiplied by `scale`, as for the cooperative velocity.
    RigidGrasp {
        /// Mission index of the second arm (the first is the task's `robot`).
        other: usize,
        /// Gain (1/s) pulling the two implied object poses together.
        stress_gain: f64,
        /// Scale of `J` and the reference (conditioning, not the solution).
        scale: f64,
        /// When the two implied object poses count as one.
        tolerance: Tolerance,
    },
    /// Every control variable of the robot at zero.
    Stop,
}

/// One task of the unified list.
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    /// Its unique name in the mission (actions and conditions refer to it).
    pub name: String,
    /// The kind as written in the config.
    pub kind_name: TaskKind,
    /// The robot it acts on (the first of the pair for a rigid grasp).
    pub robot: usize,
    /// The kind with its checked parameters.
    pub kind: Kind,
}

impl Task {
    /// Robots this task involves.
    pub fn robots(&self) -> Vec<usize> {
        match self.kind {
            Kind::RigidGrasp { other, .. } => vec![self.robot, other],
            _ => vec![self.robot],
        }
    }
}
