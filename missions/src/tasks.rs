//! The task library. Each task turns the [`View`] into one priority level (activation,
//! Jacobian, reference) and applies it to the solver, and reports how it is doing.
//!
//! Twists are `[w; v]`, in world axes. The UVMS columns are `[qdot; v; w]` with `v`, `w` in
//! the vehicle frame, so vehicle rows carry `wRv`.

use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Vector3};
use tandem_robots::frames::{cartesian_error, reduced_versor_lemma, saturate, skew};
use tandem_robots::panda::PandaFrame;
use tandem_tpik::bell::{decreasing, increasing};
use tandem_tpik::Solver;

use crate::config::{SaturationNorm, TaskKind};
use crate::mission::RobotModel;
use crate::view::{RobotView, View};

/// A 6-vector twist `[w; v]`.
pub type Twist = SVector<f64, 6>;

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
    /// translates (see [`heading_jacobian`]).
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

/// How a task did this tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outcome {
    /// Largest entry of its activation, transition factor included.
    pub activation: f64,
    /// Main error: distance (m), angle (rad) or scalar, by kind.
    pub error: f64,
    /// Angular error where the task has one (rad).
    pub angle_error: f64,
    /// Whether its goal condition holds.
    pub reached: bool,
    /// The task's reference twist (object motion: the arm's `xref`).
    pub reference: Option<Twist>,
}

/// Applies one level, activation scaled by `factor`; returns the largest activation.
#[inline]
fn level<const R: usize, const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    a: SVector<f64, R>,
    j: &SMatrix<f64, R, N>,
    x: &SVector<f64, R>,
) -> f64 {
    let a = a * factor;
    if factor > 0.0 {
        stack.level(&a, j, x);
    }
    a.max()
}

/// `v` scaled down to `limit` in `norm`, unchanged when it is within.
pub fn saturate_in(v: &Vector3<f64>, limit: f64, norm: SaturationNorm) -> Vector3<f64> {
    match norm {
        SaturationNorm::Euclidean => saturate(v, limit),
        SaturationNorm::Max => {
            let m = v.amax();
            if m > limit {
                v / m * limit
            } else {
                *v
            }
        }
    }
}

/// `gain [sat(ang); sat(lin)]`.
fn pose_reference(
    ang: &Vector3<f64>,
    lin: &Vector3<f64>,
    gain: f64,
    saturation: f64,
    norm: SaturationNorm,
) -> Twist {
    let a = saturate_in(&(ang * gain), saturation, norm);
    let l = saturate_in(&(lin * gain), saturation, norm);
    Twist::new(a.x, a.y, a.z, l.x, l.y, l.z)
}

fn clamp(x: f64, limit: f64) -> f64 {
    x.clamp(-limit, limit)
}

/// Rows of the vehicle's linear (`v`) or angular (`w`) columns.
fn vehicle_block<const N: usize>(
    offset: usize,
    m: &Matrix3<f64>,
    angular: bool,
) -> SMatrix<f64, 3, N> {
    let mut j = SMatrix::<f64, 3, N>::zeros();
    let col = offset + if angular { 10 } else { 7 };
    j.fixed_view_mut::<3, 3>(0, col).copy_from(m);
    j
}

/// `mu = sqrt(det(J J^T))` of the arm alone (base axes; invariant to the base rotation).
fn manipulability(model: &RobotModel, q: &SVector<f64, 7>) -> f64 {
    let j = match model {
        RobotModel::Panda(p) => p.jacobian_in_base(q, PandaFrame::Tool).1,
        RobotModel::Uvms(u) => u.arm.jacobian(q).1,
    };
    (j * j.transpose()).determinant().max(0.0).sqrt()
}

impl Task {
    /// Robots this task involves.
    pub fn robots(&self) -> Vec<usize> {
        match self.kind {
            Kind::RigidGrasp { other, .. } => vec![self.robot, other],
            _ => vec![self.robot],
        }
    }

    /// Evaluates the task and applies it to `stack` with its activation times `factor`
    /// (the action-transition factor). With `factor == 0` nothing is applied, but the
    /// outcome is still reported.
    pub fn apply<const N: usize>(
        &self,
        view: &View<N>,
        factor: f64,
        stack: &mut impl Solver<N>,
    ) -> Outcome {
        let rv = view.robot(self.robot);
        let off = rv.offset;
        match &self.kind {
            Kind::JointLimits {
                buffer,
                gain,
                saturation,
            } => joint_limits(stack, factor, rv, *buffer, *gain, *saturation),
            Kind::ToolPose {
                goal,
                part,
                gain,
                saturation,
                norm,
                tolerance,
            } => pose_task(
                stack,
                factor,
                &rv.tool,
                &rv.tool_jacobian,
                goal,
                *part,
                (*gain, *saturation, *norm),
                tolerance,
            ),
            Kind::ObjectMotion {
                goal,
                gain,
                saturation,
                norm,
                tolerance,
            } => match &rv.object {
                Some(o) => {
                    // The course scheme's first pass: its cached Jacobian (see CourseJacobian).
                    let jacobian = match (&o.first_pass_jacobian, view.first_pass) {
                        (Some(j), true) => j,
                        _ => &o.jacobian,
                    };
                    let mut out = pose_task(
                        stack,
                        factor,
                        &o.pose,
                        jacobian,
                        goal,
                        PosePart::Both,
                        (*gain, *saturation, *norm),
                        tolerance,
                    );
                    let (ang, lin) = cartesian_error(&o.pose, goal);
                    out.reference = Some(pose_reference(&ang, &lin, *gain, *saturation, *norm));
                    out
                }
                None => Outcome::default(),
            },
            Kind::MinAltitude { .. } => min_altitude(stack, factor, view, rv, &self.kind),
            Kind::HorizontalAttitude {
                activation,
                gain,
                saturation,
            } => horizontal_attitude(stack, factor, rv, activation, *gain, *saturation),
            Kind::Heading { .. } => heading(stack, factor, rv, &self.kind),
            Kind::DistanceToNodule { .. } => distance_to_nodule(stack, factor, rv, &self.kind),
            Kind::Altitude {
                target,
                gain,
                saturation,
                tolerance,
            } => altitude(stack, factor, rv, *target, *gain, *saturation, *tolerance),
            Kind::VehiclePose { .. } => vehicle_pose(stack, factor, rv, &self.kind),
            Kind::VehicleNullVelocity => {
                let mut j = SMatrix::<f64, 6, N>::zeros();
                j.fixed_view_mut::<6, 6>(0, off + 7).fill_with_identity();
                let act = level(stack, factor, Twist::repeat(1.0), &j, &Twist::zeros());
                Outcome {
                    activation: act,
                    reached: true,
                    ..Outcome::default()
                }
            }
            Kind::Manipulability { min, band, gain } => {
                manipulability_task(stack, factor, rv, *min, *band, *gain)
            }
            Kind::RigidGrasp { .. } => rigid_grasp(stack, factor, view, rv, &self.kind),
            Kind::Stop => {
                let act = match rv.model {
                    RobotModel::Panda(_) => stop_level::<7, N>(stack, factor, off),
                    RobotModel::Uvms(_) => stop_level::<13, N>(stack, factor, off),
                };
                Outcome {
                    activation: act,
                    reached: true,
                    ..Outcome::default()
                }
            }
        }
    }
}

/// The vehicle of a vehicle task's robot (the config checked that it has one).
fn vehicle_of<const N: usize>(rv: &RobotView<N>) -> &crate::view::VehicleView {
    rv.vehicle
        .as_ref()
        .expect("validated: vehicle task on a uvms")
}

/// [`Kind::JointLimits`]: every joint away from its limits by `buffer` (rad).
fn joint_limits<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    buffer: f64,
    gain: f64,
    saturation: f64,
) -> Outcome {
    let (qmin, qmax) = rv.model.joint_limits();
    let mut a = SVector::<f64, 7>::zeros();
    let mut x = SVector::<f64, 7>::zeros();
    let mut margin = f64::INFINITY;
    for i in 0..7 {
        let q = rv.q[i];
        a[i] = decreasing(qmin[i], qmin[i] + buffer, 0.0, 1.0, q)
            + increasing(qmax[i] - buffer, qmax[i], 0.0, 1.0, q);
        let mid = 0.5 * (qmin[i] + qmax[i]);
        let toward = if q <= mid {
            qmin[i] + buffer
        } else {
            qmax[i] - buffer
        };
        x[i] = clamp(gain * (toward - q), saturation);
        margin = margin.min(q - qmin[i]).min(qmax[i] - q);
    }
    let mut j = SMatrix::<f64, 7, N>::zeros();
    j.fixed_view_mut::<7, 7>(0, rv.offset).fill_with_identity();
    let activation = level(stack, factor, a, &j, &x);
    Outcome {
        activation,
        error: margin,
        reached: margin >= 0.0,
        ..Outcome::default()
    }
}

/// [`Kind::MinAltitude`]: the vehicle above the seabed, or the tool above the table.
fn min_altitude<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    view: &View<N>,
    rv: &RobotView<N>,
    kind: &Kind,
) -> Outcome {
    let Kind::MinAltitude {
        vehicle,
        min,
        band,
        target,
        gain,
        saturation,
    } = kind
    else {
        unreachable!("min_altitude of another kind");
    };
    let (altitude, j) = if *vehicle {
        let v = vehicle_of(rv);
        let mut j = SMatrix::<f64, 1, N>::zeros();
        // d(altitude)/dt = e_z . (wRv v)
        j.fixed_view_mut::<1, 3>(0, rv.offset + 7)
            .copy_from(&v.rotation.fixed_rows::<1>(2));
        (v.altitude, j)
    } else {
        (
            rv.tool.translation.vector.z - view.table_z,
            rv.tool_jacobian.fixed_rows::<1>(5).into_owned(),
        )
    };
    let a = SVector::<f64, 1>::new(decreasing(*min, min + band, 0.0, 1.0, altitude));
    let x = SVector::<f64, 1>::new(clamp(gain * (target - altitude), *saturation));
    let activation = level(stack, factor, a, &j, &x);
    Outcome {
        activation,
        error: altitude,
        reached: altitude >= *min,
        ..Outcome::default()
    }
}

/// [`Kind::HorizontalAttitude`]: the vehicle's z axis toward the world's.
fn horizontal_attitude<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    activation: &[f64; 2],
    gain: f64,
    saturation: f64,
) -> Outcome {
    let v = vehicle_of(rv);
    let kv: Vector3<f64> = v.rotation.column(2).into_owned();
    let rho = reduced_versor_lemma(&Vector3::z(), &kv);
    let theta = rho.norm();
    let a = SVector::<f64, 1>::new(increasing(activation[0], activation[1], 0.0, 1.0, theta));
    let mut j = SMatrix::<f64, 1, N>::zeros();
    if theta > 1e-12 {
        // d(theta)/dt = n . w_world, n the axis turning world z into vehicle z.
        let n = rho / theta;
        j.fixed_view_mut::<1, 3>(0, rv.offset + 10)
            .copy_from(&(n.transpose() * v.rotation));
    }
    let x = SVector::<f64, 1>::new(clamp(-gain * theta, saturation));
    let act = level(stack, factor, a, &j, &x);
    Outcome {
        activation: act,
        error: theta,
        angle_error: theta,
        reached: theta < activation[0],
        ..Outcome::default()
    }
}

/// [`Kind::Heading`]: the vehicle's x axis toward its horizontal target direction.
fn heading<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    kind: &Kind,
) -> Outcome {
    let Kind::Heading {
        target,
        activation,
        gain,
        saturation,
        angle_tolerance,
    } = kind
    else {
        unreachable!("heading of another kind");
    };
    let v = vehicle_of(rv);
    let (rho, j) = heading_jacobian::<N>(v, rv.offset, target);
    let theta = rho.norm();
    let a = activation.map_or(1.0, |r| increasing(r[0], r[1], 0.0, 1.0, theta));
    let x = saturate(&(-rho * *gain), *saturation);
    let act = level(stack, factor, SVector::<f64, 3>::repeat(a), &j, &x);
    Outcome {
        activation: act,
        error: theta,
        angle_error: theta,
        reached: theta < *angle_tolerance,
        ..Outcome::default()
    }
}

/// [`Kind::DistanceToNodule`]: the arm base horizontally within reach of the nodule.
fn distance_to_nodule<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    kind: &Kind,
) -> Outcome {
    let Kind::DistanceToNodule {
        point,
        target,
        band,
        gain,
        saturation,
    } = kind
    else {
        unreachable!("distance_to_nodule of another kind");
    };
    let off = rv.offset;
    let v = vehicle_of(rv);
    let p = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0)); // I - k k^T
    let d1 = p * (point - v.arm_base);
    let dist = d1.norm();
    let a = increasing(target - band, *target, 0.0, 1.0, dist);
    // Pull to the inner edge of the band, where the task switches itself off.
    let inner = target - band;
    let t_bar = if dist > 1e-12 {
        d1 * (inner / dist)
    } else {
        Vector3::zeros()
    };
    let x = saturate(&((t_bar - d1) * *gain), *saturation);
    // d1' = -(I - kk^T)(wRv v + (wRv w) x (wRv r_b)) = -(I-kk^T) R v + (I-kk^T) R [r_b x] w
    let pr = p * v.rotation;
    let mut j = vehicle_block::<N>(off, &(-pr), false);
    j += vehicle_block::<N>(off, &(pr * skew(&v.mount)), true);
    let act = level(stack, factor, SVector::<f64, 3>::repeat(a), &j, &x);
    Outcome {
        activation: act,
        error: dist,
        reached: dist <= *target,
        ..Outcome::default()
    }
}

/// [`Kind::Altitude`]: the vehicle at `target` (m) above the seabed.
fn altitude<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    target: f64,
    gain: f64,
    saturation: f64,
    tolerance: f64,
) -> Outcome {
    let v = vehicle_of(rv);
    let mut j = SMatrix::<f64, 1, N>::zeros();
    j.fixed_view_mut::<1, 3>(0, rv.offset + 7)
        .copy_from(&v.rotation.fixed_rows::<1>(2));
    let err = v.altitude - target;
    let x = SVector::<f64, 1>::new(clamp(-gain * err, saturation));
    let act = level(stack, factor, SVector::<f64, 1>::new(1.0), &j, &x);
    Outcome {
        activation: act,
        error: err,
        reached: err.abs() < tolerance,
        ..Outcome::default()
    }
}

/// [`Kind::VehiclePose`]: the vehicle's position or orientation toward its goal.
fn vehicle_pose<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    kind: &Kind,
) -> Outcome {
    let Kind::VehiclePose {
        goal,
        part,
        gain,
        saturation,
        tolerance,
    } = kind
    else {
        unreachable!("vehicle_pose of another kind");
    };
    let off = rv.offset;
    let v = vehicle_of(rv);
    let (ang, lin) = cartesian_error(&v.pose.isometry(), goal);
    let (e, j) = match part {
        PosePart::Orientation => (ang, vehicle_block::<N>(off, &v.rotation, true)),
        _ => (lin, vehicle_block::<N>(off, &v.rotation, false)),
    };
    let x = saturate(&(e * *gain), *saturation);
    let act = level(stack, factor, SVector::<f64, 3>::repeat(1.0), &j, &x);
    let reached = match part {
        PosePart::Orientation => ang.norm() < tolerance.angle,
        _ => lin.norm() < tolerance.position,
    };
    Outcome {
        activation: act,
        error: lin.norm(),
        angle_error: ang.norm(),
        reached,
        ..Outcome::default()
    }
}

/// [`Kind::Manipulability`]: the arm's manipulability above `min`.
fn manipulability_task<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    min: f64,
    band: f64,
    gain: f64,
) -> Outcome {
    let mu = manipulability(&rv.model, &rv.q);
    let a = decreasing(min, min + band, 0.0, 1.0, mu);
    let mut act = 0.0;
    if a * factor > 0.0 {
        // d(mu)/dq by central differences: the analytic one needs the kinematic Hessian.
        let h = 1e-6;
        let mut j = SMatrix::<f64, 1, N>::zeros();
        for k in 0..7 {
            let mut qp = rv.q;
            let mut qm = rv.q;
            qp[k] += h;
            qm[k] -= h;
            j[(0, rv.offset + k)] =
                (manipulability(&rv.model, &qp) - manipulability(&rv.model, &qm)) / (2.0 * h);
        }
        let x = SVector::<f64, 1>::new(gain * (min + band - mu));
        act = level(stack, factor, SVector::<f64, 1>::new(a), &j, &x);
    }
    Outcome {
        activation: act,
        error: mu,
        reached: mu >= min,
        ..Outcome::default()
    }
}

/// [`Kind::RigidGrasp`]: both arms move the object alike (nothing until both hold it).
fn rigid_grasp<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    view: &View<N>,
    rv: &RobotView<N>,
    kind: &Kind,
) -> Outcome {
    let Kind::RigidGrasp {
        other,
        stress_gain,
        scale,
        tolerance,
    } = kind
    else {
        unreachable!("rigid_grasp of another kind");
    };
    let other = view.robot(*other);
    match (&rv.object, &other.object) {
        (Some(a), Some(b)) => {
            let j = (a.jacobian - b.jacobian) * *scale;
            let (ang, lin) = cartesian_error(&a.pose, &b.pose);
            let x = pose_reference(
                &ang,
                &lin,
                *stress_gain,
                f64::INFINITY,
                SaturationNorm::Euclidean,
            ) * *scale;
            let act = level(stack, factor, Twist::repeat(1.0), &j, &x);
            let reached = lin.norm() < tolerance.position && ang.norm() < tolerance.angle;
            Outcome {
                activation: act,
                error: lin.norm(),
                angle_error: ang.norm(),
                reached,
                ..Outcome::default()
            }
        }
        _ => Outcome::default(),
    }
}

fn stop_level<const R: usize, const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    off: usize,
) -> f64 {
    let mut j = SMatrix::<f64, R, N>::zeros();
    j.fixed_view_mut::<R, R>(0, off).fill_with_identity();
    level(
        stack,
        factor,
        SVector::<f64, R>::repeat(1.0),
        &j,
        &SVector::<f64, R>::zeros(),
    )
}

#[allow(clippy::too_many_arguments)]
fn pose_task<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    pose: &Isometry3<f64>,
    jacobian: &SMatrix<f64, 6, N>,
    goal: &Isometry3<f64>,
    part: PosePart,
    (gain, saturation, norm): (f64, f64, SaturationNorm),
    tolerance: &Tolerance,
) -> Outcome {
    let (ang, lin) = cartesian_error(pose, goal);
    let x = pose_reference(&ang, &lin, gain, saturation, norm);
    let activation = match part {
        PosePart::Both => level(stack, factor, Twist::repeat(1.0), jacobian, &x),
        PosePart::Orientation => level(
            stack,
            factor,
            SVector::<f64, 3>::repeat(1.0),
            &jacobian.fixed_rows::<3>(0).into_owned(),
            &x.fixed_rows::<3>(0).into_owned(),
        ),
        PosePart::Position => level(
            stack,
            factor,
            SVector::<f64, 3>::repeat(1.0),
            &jacobian.fixed_rows::<3>(3).into_owned(),
            &x.fixed_rows::<3>(3).into_owned(),
        ),
    };
    let (e, a) = (lin.norm(), ang.norm());
    let reached = match part {
        PosePart::Both => e < tolerance.position && a < tolerance.angle,
        PosePart::Position => e < tolerance.position,
        PosePart::Orientation => a < tolerance.angle,
    };
    Outcome {
        activation,
        error: e,
        angle_error: a,
        reached,
        reference: None,
    }
}

/// Misalignment `rho = theta n` (reduced versor lemma) from the vehicle x axis `a = i_v` to
/// the horizontal target direction `b = n_d`, and its Jacobian `d rho / dt = J ydot` (world
/// frame):
///
/// `rho' = n n^T (w_b - w_a) + theta/sin(theta) (I - n n^T) ([b x][a x] w_a - [a x][b x] w_b)`
///
/// with `w_a = wRv w` the vehicle's angular velocity and, toward a point,
/// `w_b = -(1/|d1|^2) [d1 x] (I - k k^T) wRv v` the rate at which the horizontal direction
/// to the point turns as the vehicle moves (the report's derivation). The report writes
/// the `w_b` term with the `w_a` structure (`[b x][a x]`); that is exact for `w_a` only,
/// and finite differences (`missions/tests/task_jacobians.rs`) confirm this form.
pub fn heading_jacobian<const N: usize>(
    v: &crate::view::VehicleView,
    off: usize,
    target: &HeadingTarget,
) -> (Vector3<f64>, SMatrix<f64, 3, N>) {
    let a: Vector3<f64> = v.rotation.column(0).into_owned();
    let horizontal = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0));
    let (b, d1) = match target {
        HeadingTarget::Point(p) => {
            let d1 = horizontal * (p - v.pose.position);
            (d1.normalize(), Some(d1))
        }
        HeadingTarget::Yaw(yaw) => (Vector3::new(yaw.cos(), yaw.sin(), 0.0), None),
    };
    let rho = reduced_versor_lemma(&a, &b);
    let theta = rho.norm();
    // Coefficients of w_a and w_b; at theta -> 0 both tend to -+(I - a a^T).
    let (ka, kb) = if theta < 1e-9 {
        let p = Matrix3::identity() - a * a.transpose();
        (-p, p)
    } else {
        let n = rho / theta;
        let nnt = n * n.transpose();
        let side = (theta / theta.sin()) * (Matrix3::identity() - nnt);
        (
            -nnt + side * skew(&b) * skew(&a),
            nnt - side * skew(&a) * skew(&b),
        )
    };
    let mut j = vehicle_block::<N>(off, &(ka * v.rotation), true);
    if let Some(d1) = d1 {
        let lin = -(1.0 / d1.norm_squared()) * kb * skew(&d1) * horizontal * v.rotation;
        j += vehicle_block::<N>(off, &lin, false);
    }
    (rho, j)
}

/// Applies the cooperative-velocity level (`A = I`, `J = s J_o`, `xdot = s xtilde`, `s` the
/// constraint scale) for robot `robot`; false when the robot holds no object.
pub fn apply_cooperative_velocity<const N: usize>(
    view: &View<N>,
    robot: usize,
    xtilde: &Twist,
    scale: f64,
    stack: &mut impl Solver<N>,
) -> bool {
    match &view.robot(robot).object {
        Some(o) => {
            // Scaling an equality level by `scale` keeps its solutions and moves its Gram
            // eigenvalues (scale^2 sigma^2) out of the damped band.
            stack.level(
                &Twist::repeat(1.0),
                &(o.jacobian * scale),
                &(xtilde * scale),
            );
            true
        }
        None => false,
    }
}

/// A robot's object twist from its controls, `J_o ydot`.
pub fn object_twist<const N: usize>(rv: &RobotView<N>, ydot: &SVector<f64, N>) -> Option<Twist> {
    rv.object.as_ref().map(|o| o.jacobian * ydot)
}

/// Singular values of `J_o` at or below this are dropped from [`object_projector`].
pub const PROJECTOR_EPS: f64 = 1e-9;

/// `H = J_o pinv(J_o)`: the projector onto the object twists an arm can produce, built as
/// `U_r U_r^T` from the left singular vectors kept (singular values above
/// [`PROJECTOR_EPS`]), which makes it exactly symmetric.
pub fn object_projector(j_o: &SMatrix<f64, 6, 7>) -> SMatrix<f64, 6, 6> {
    let svd = nalgebra::SVD::new_unordered(*j_o, true, false);
    let u = svd.u.expect("U was requested");
    let mut h = SMatrix::<f64, 6, 6>::zeros();
    for (i, &s) in svd.singular_values.iter().enumerate() {
        if s > PROJECTOR_EPS {
            let ui = u.column(i);
            h.ger(1.0, &ui, &ui, 1.0);
        }
    }
    h
}

/// The `H` an arm reports to the coordinator under `coordination`'s scheme: ours, the
/// [`realizable_projector`] of the scaled level `s J_o`; the course's, `J_o pinv(J_o)`
/// ([`object_projector`]).
pub fn cooperation_projector(
    coordination: &crate::mission::Coordination,
    j_o: &SMatrix<f64, 6, 7>,
    threshold: f64,
) -> SMatrix<f64, 6, 6> {
    match coordination.scheme {
        crate::config::Scheme::Tandem => {
            realizable_projector(&(j_o * coordination.constraint_scale), threshold)
        }
        crate::config::Scheme::Course => object_projector(j_o),
    }
}

/// The projector onto the object twists the arm's solver realizes without damping, for a
/// level of Jacobian `j_o` whose Gram eigenvalues `sigma^2` the solver damps below
/// `threshold`: `H = sum_j Increasing(threshold, 2 threshold, 0, 1, sigma_j^2) u_j u_j^T`.
///
/// Equal to [`object_projector`] for a well-conditioned arm. Near a singularity it leaves
/// out the twists the arm would only produce in part, so that the coordinator asks every
/// arm for a twist they all achieve exactly (a damped arm would otherwise lag behind the
/// others and stress the object).
pub fn realizable_projector(j_o: &SMatrix<f64, 6, 7>, threshold: f64) -> SMatrix<f64, 6, 6> {
    let svd = nalgebra::SVD::new_unordered(*j_o, true, false);
    let u = svd.u.expect("U was requested");
    let mut h = SMatrix::<f64, 6, 6>::zeros();
    for (i, &s) in svd.singular_values.iter().enumerate() {
        let w = if threshold > 0.0 {
            increasing(threshold, 2.0 * threshold, 0.0, 1.0, s * s)
        } else {
            f64::from(s > PROJECTOR_EPS)
        };
        if w > 0.0 {
            let ui = u.column(i);
            h.ger(w, &ui, &ui, 1.0);
        }
    }
    h
}
