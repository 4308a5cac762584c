//! The mission file as written: TOML through serde, every key checked, with spans kept for
//! error messages. [`crate::Mission::parse`] turns it into a [`crate::Mission`].

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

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

/// Transition shape into an action.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// Activations blended over `mission.transition_s`.
    Smooth,
    /// Activations switched at once.
    Binary,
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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    pub mission: RawMission,
    #[serde(default)]
    pub world: RawWorld,
    pub robots: Vec<Spanned<RawRobot>>,
    #[serde(default)]
    pub goals: BTreeMap<String, Spanned<RawPose>>,
    pub tasks: Vec<Spanned<RawTask>>,
    pub actions: Vec<Spanned<RawAction>>,
    #[serde(default)]
    pub coordination: RawCoordination,
    #[serde(default)]
    pub faults: RawFaults,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMission {
    pub name: String,
    pub control: Control,
    pub dt: Spanned<f64>,
    pub max_time_s: Spanned<f64>,
    #[serde(default)]
    pub transition_s: Option<Spanned<f64>>,
    #[serde(default)]
    pub rate_hz: Option<Spanned<f64>>,
    #[serde(default)]
    pub solver: RawSolver,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSolver {
    pub lambda: Option<Spanned<f64>>,
    pub threshold: Option<Spanned<f64>>,
    pub eta: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWorld {
    pub table_z: Option<Spanned<f64>>,
    pub seabed_z: Option<Spanned<f64>>,
    pub nodule: Option<Spanned<[f64; 3]>>,
    pub object: Option<Spanned<RawObject>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawObject {
    pub centre: Spanned<[f64; 3]>,
    #[serde(default)]
    pub rpy: Option<Spanned<[f64; 3]>>,
    pub length: Spanned<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPose {
    pub xyz: Spanned<[f64; 3]>,
    #[serde(default)]
    pub rpy: Option<Spanned<[f64; 3]>>,
    /// A second rotation applied after `rpy` (in the rotated frame), e.g. the course's
    /// `rpy(pi, pi/9, 0) * Rz(pi)`.
    #[serde(default)]
    pub then_rpy: Option<Spanned<[f64; 3]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRobot {
    pub name: Spanned<String>,
    pub model: Spanned<ModelName>,
    #[serde(default)]
    pub base: Option<Spanned<RawPose>>,
    #[serde(default)]
    pub tool: Option<Spanned<RawPose>>,
    #[serde(default)]
    /// Each joint spanned, so a joint outside its limits is pointed at.
    pub q0: Option<Spanned<[Spanned<f64>; 7]>>,
    #[serde(default)]
    pub vehicle0: Option<Spanned<[f64; 6]>>,
}

/// One task: the fields that apply depend on `kind` (checked when compiling).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTask {
    pub name: Spanned<String>,
    pub kind: Spanned<TaskKind>,
    pub robot: Option<Spanned<String>>,
    pub robots: Option<Spanned<Vec<String>>>,
    pub goal: Option<Spanned<String>>,
    pub gain: Option<Spanned<f64>>,
    pub saturation: Option<Spanned<f64>>,
    pub saturation_norm: Option<Spanned<SaturationNorm>>,
    pub buffer: Option<Spanned<f64>>,
    pub min: Option<Spanned<f64>>,
    pub band: Option<Spanned<f64>>,
    pub target: Option<Spanned<f64>>,
    pub activation: Option<Spanned<[f64; 2]>>,
    pub toward: Option<Spanned<String>>,
    pub yaw: Option<Spanned<f64>>,
    pub stress_gain: Option<Spanned<f64>>,
    pub scale: Option<Spanned<f64>>,
    pub position_tolerance: Option<Spanned<f64>>,
    pub angle_tolerance: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAction {
    pub name: Spanned<String>,
    pub tasks: Vec<Spanned<String>>,
    #[serde(default)]
    pub cooperative: bool,
    #[serde(default)]
    pub grasp: bool,
    #[serde(default)]
    pub transition: Option<Shape>,
    #[serde(default)]
    pub until: Option<Spanned<RawCondition>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCondition {
    #[serde(default)]
    pub reached: Vec<Spanned<String>>,
    #[serde(default)]
    pub engaged: Vec<Spanned<String>>,
    #[serde(default)]
    pub engaged_above: Option<Spanned<f64>>,
    #[serde(default)]
    pub after_s: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFaults {
    pub stale_ticks: Option<Spanned<u64>>,
    pub coop_wait_ticks: Option<Spanned<u64>>,
    pub lockstep_watchdog_s: Option<Spanned<f64>>,
    pub max_restarts: Option<Spanned<u64>>,
    pub restart_window_s: Option<Spanned<f64>>,
    pub backoff_initial_s: Option<Spanned<f64>>,
    pub backoff_max_s: Option<Spanned<f64>>,
    pub hang_timeout_s: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCoordination {
    pub scheme: Option<Spanned<Scheme>>,
    pub mu0: Option<Spanned<f64>>,
    pub stress_gain: Option<Spanned<f64>>,
    pub constraint_scale: Option<Spanned<f64>>,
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

impl RawTask {
    /// `(name, span)` of every optional field that is set.
    pub fn set_fields(&self) -> Vec<(&'static str, std::ops::Range<usize>)> {
        let mut out = Vec::new();
        macro_rules! check {
            ($($f:ident),*) => {$(
                if let Some(v) = &self.$f {
                    out.push((stringify!($f), v.span()));
                }
            )*};
        }
        check!(
            robot,
            robots,
            goal,
            gain,
            saturation,
            saturation_norm,
            buffer,
            min,
            band,
            target,
            activation,
            toward,
            yaw,
            stress_gain,
            scale,
            position_tolerance,
            angle_tolerance
        );
        out
    }
}
