//! The names a mission file chooses among: how the robots are controlled, their models,
//! the saturation norm, the cooperation scheme and the task kinds.

use serde::Deserialize;

/// How the robots are controlled.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Control {
    /// One controller over every robot (for example the bimanual rigid grasp).
    Central,
    /// One controller per robot, plus the coordinator in cooperative actions.
    PerRobot,
}

/// Robot models.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ModelName {
    /// Franka Emika Panda (7 joints).
    Panda,
    /// Underwater vehicle with the Robust 7-DOF arm (13 control variables).
    Uvms,
}

/// How a reference 3-vector is bounded by its task's `saturation`.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SaturationNorm {
    /// Scaled down to Euclidean norm `saturation` (the direction is kept).
    #[default]
    Euclidean,
    /// Scaled down until its largest entry is `saturation` (the course code's `Saturate`;
    /// the direction is kept too, the bound is looser off the axes).
    Max,
}

/// The cooperation scheme of `[coordination]`.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Ours: the realizable projector, the constraint scale, the optional stress feedback
    /// (docs/MATH.md, section Cooperation).
    #[default]
    Tandem,
    /// The course code's: `H = J_o pinv(J_o)`, no constraint scale, no stress feedback.
    Course,
}

/// Task kinds of the library (see `crate::tasks` for what each does).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// Every joint away from its limits.
    JointLimits,
    /// The tool's pose toward a named goal.
    ToolPose,
    /// The tool's position toward a named goal.
    ToolPosition,
    /// The tool's orientation toward a named goal.
    ToolOrientation,
    /// The tool at least `min` (m) above the table.
    MinAltitude,
    /// The vehicle at least `min` (m) above the seabed.
    VehicleMinAltitude,
    /// The vehicle's z axis along the world's (no roll, no pitch).
    HorizontalAttitude,
    /// The vehicle's x axis toward the nodule, a goal's position or a yaw (horizontally).
    Heading,
    /// The arm base within `target` (m) of the nodule, horizontally.
    DistanceToNodule,
    /// The vehicle at `target` (m) above the seabed.
    Altitude,
    /// The vehicle's position toward a named goal.
    VehiclePosition,
    /// The vehicle's orientation toward a named goal.
    VehicleOrientation,
    /// The vehicle at rest.
    VehicleNullVelocity,
    /// The arm's manipulability above `min`.
    Manipulability,
    /// The grasped object toward a named goal (the arm's wish in cooperative actions).
    ObjectMotion,
    /// Two arms move the grasped object alike (central control).
    RigidGrasp,
    /// Every control variable of the robot at zero.
    Stop,
}

impl TaskKind {
    /// The optional fields this kind reads (besides `name` and `kind`).
    pub fn fields(self) -> &'static [&'static str] {
        use TaskKind::*;
        match self {
            JointLimits => &["robot", "buffer", "gain", "saturation"],
            ToolPose | ToolPosition | ToolOrientation | ObjectMotion => &[
                "robot",
                "goal",
                "gain",
                "saturation",
                "saturation_norm",
                "position_tolerance",
                "angle_tolerance",
            ],
            VehiclePosition | VehicleOrientation => &[
                "robot",
                "goal",
                "gain",
                "saturation",
                "position_tolerance",
                "angle_tolerance",
            ],
            MinAltitude | VehicleMinAltitude => {
                &["robot", "min", "band", "target", "gain", "saturation"]
            }
            HorizontalAttitude => &["robot", "activation", "gain", "saturation"],
            Heading => &[
                "robot",
                "toward",
                "yaw",
                "activation",
                "gain",
                "saturation",
                "angle_tolerance",
            ],
            DistanceToNodule => &["robot", "target", "band", "gain", "saturation"],
            Altitude => &[
                "robot",
                "target",
                "gain",
                "saturation",
                "position_tolerance",
            ],
            VehicleNullVelocity | Stop => &["robot"],
            Manipulability => &["robot", "min", "band", "gain"],
            RigidGrasp => &[
                "robots",
                "stress_gain",
                "scale",
                "position_tolerance",
                "angle_tolerance",
            ],
        }
    }

    /// The name as written in the config.
    pub fn name(self) -> &'static str {
        use TaskKind::*;
        match self {
            JointLimits => "joint_limits",
            ToolPose => "tool_pose",
            ToolPosition => "tool_position",
            ToolOrientation => "tool_orientation",
            MinAltitude => "min_altitude",
            VehicleMinAltitude => "vehicle_min_altitude",
            HorizontalAttitude => "horizontal_attitude",
            Heading => "heading",
            DistanceToNodule => "distance_to_nodule",
            Altitude => "altitude",
            VehiclePosition => "vehicle_position",
            VehicleOrientation => "vehicle_orientation",
            VehicleNullVelocity => "vehicle_null_velocity",
            Manipulability => "manipulability",
            ObjectMotion => "object_motion",
            RigidGrasp => "rigid_grasp",
            Stop => "stop",
        }
    }

    /// Whether the kind needs a robot with a vehicle.
    pub fn needs_vehicle(self) -> bool {
        use TaskKind::*;
        matches!(
            self,
            VehicleMinAltitude
                | HorizontalAttitude
                | Heading
                | DistanceToNodule
                | Altitude
                | VehiclePosition
                | VehicleOrientation
                | VehicleNullVelocity
        )
    }
}

/// The plant's engine (`[plant] engine`).
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Engine {
    /// Integrates every commanded velocity exactly (no dynamics, no forces).
    #[default]
    Kinematic,
    /// MuJoCo 3.17.0 dynamics (built with `--features mujoco`, docs/PHYSICS.md).
    Mujoco,
}
