//! The payloads exchanged by the plant, the controllers and the coordinator.
//!
//! Every payload is `#[repr(C)]`, `Copy`, and self-contained (fixed arrays, no pointers), so
//! that the same bytes can be shared between processes. The in-process simulation and the
//! processes use the very same types: one place for each fact. This crate imports nothing of
//! the project.
//!
//! Conventions: twists `[w; v]`; poses as position (m) plus unit quaternion `[x, y, z, w]`;
//! vehicle pose `eta = [x, y, z, roll, pitch, yaw]`.
//!
//! No transport here: the iceoryx2 services are opened by `tandem-bus`; only iceoryx2's
//! marker trait for shareable types (and its derive) is needed. `docs/ABI.md` lists every
//! service, type name and layout for third-party clients.
#![warn(missing_docs)]

pub mod cdr;
mod cdr_fields;
pub mod fit;
pub mod force;
mod payload;
pub mod protocol;
mod role;
pub mod topics;
pub mod trim;
pub use payload::{payload_fits, Payload};

pub use fit::{header_fits, Fits, Limit, Misfit, Sizes, EPOCH_AHEAD};
pub use force::{ForceHistogram, GraspForce, PhysicsState};
pub use iceoryx2_bb_derive_macros::ZeroCopySend;
pub use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
pub use role::{ParseRoleError, Role};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Robots a mission may have.
pub const MAX_ROBOTS: usize = 16;
/// Tasks one controller may report in its status.
pub const MAX_TASKS: usize = 32;
/// Joints of every arm (Panda and Robust arm).
pub const ARM_JOINTS: usize = 7;
/// Actions a mission may have.
pub const MAX_ACTIONS: usize = 16;

/// Sent with every payload: which tick it belongs to and who sent it.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.Header.v1")]
#[serde(default)]
pub struct Header {
    /// Control tick the payload belongs to.
    pub tick: u64,
    /// Sender's message counter (per service, starts at 0 each epoch).
    pub seq: u64,
    /// Sender's epoch: changes when the sender restarts.
    pub epoch: u64,
    /// Monotonic clock at sending (ns); 0 in the in-process simulation.
    pub stamp_ns: u64,
}

/// State of one robot, as measured by the plant.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.RobotState.v1")]
#[serde(default)]
pub struct RobotState {
    /// Joint positions (rad).
    pub q: [f64; ARM_JOINTS],
    /// Joint velocities applied during the last tick (rad/s).
    pub qdot: [f64; ARM_JOINTS],
    /// Vehicle pose `eta` (UVMS only; zero otherwise).
    pub vehicle: [f64; 6],
    /// Vehicle velocity `[v; w]` in the vehicle frame applied during the last tick.
    pub vehicle_velocity: [f64; 6],
    /// Altitude above the seabed from the plant's altitude sensor (m; UVMS only).
    pub altitude: f64,
    /// 1 when the plant held this robot (zero velocity) during the last tick.
    pub held: u8,
    /// 1 when the robot has a vehicle.
    pub has_vehicle: u8,
    /// Padding (zero).
    #[serde(skip)]
    pub _pad: [u8; 6],
}

/// The carried object.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.ObjectState.v3")]
#[serde(default)]
pub struct ObjectState {
    /// 1 once grasped.
    pub attached: u8,
    /// Padding (zero).
    #[serde(skip)]
    pub _pad: [u8; 7],
    /// Object centre (m, world).
    pub position: [f64; 3],
    /// Object orientation, unit quaternion `[x, y, z, w]`.
    pub orientation: [f64; 4],
    /// Grasp stress: largest distance between the object poses the arms imply (m).
    pub stress_position_m: f64,
    /// Grasp stress: largest angle between the object poses the arms imply (rad).
    pub stress_angle_rad: f64,
    /// Once grasped, each robot's tool-to-object transform `[x, y, z, qx, qy, qz, qw]`,
    /// fixed at the grasp: with it the state is a complete checkpoint of the world.
    #[serde(with = "trim")]
    #[schemars(with = "Vec<[f64; 7]>")]
    pub grasp: [[f64; 7]; MAX_ROBOTS],
}

/// Everything the plant measures, once per tick.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.PlantState.v6")]
#[serde(default)]
pub struct PlantState {
    /// Tick, sender sequence and epoch, send time (see [`Header`]).
    pub header: Header,
    /// Simulated time (s) = tick * dt.
    pub time_s: f64,
    /// Robots in use (the first `robot_count` entries of `robots`).
    pub robot_count: u32,
    /// Padding (zero).
    #[serde(skip)]
    pub _pad: u32,
    /// Each robot, by mission index (entries past `robot_count` unused).
    #[serde(with = "trim")]
    #[schemars(with = "Vec<RobotState>")]
    pub robots: [RobotState; MAX_ROBOTS],
    /// The carried object (meaningful only when the mission has one).
    pub object: ObjectState,
    /// Largest joint-limit violation so far in the run (rad; 0 when never violated).
    pub max_joint_limit_violation_rad: f64,
    /// Largest grasp stress so far (m).
    pub max_stress_position_m: f64,
    /// Largest grasp stress so far (rad).
    pub max_stress_angle_rad: f64,
    /// The mission phase the plant followed last: a restarted phase owner resumes from it.
    pub phase: MissionPhase,
    /// Real time: how late the step that produced this state started after its deadline
    /// (us); 0 in lockstep.
    pub lateness_us: f64,
    /// Real time: state-to-command latency of the command each robot got in that step
    /// (us): from the plant's publish of the command's state to the controller's send; 0
    /// when the robot was held or in lockstep.
    #[serde(with = "trim")]
    #[schemars(with = "Vec<f64>")]
    pub command_latency_us: [f64; MAX_ROBOTS],
    /// The tick of the command each robot moved on in that step ([`NO_COMMAND`]: held
    /// without one). While the object is held the arms' ticks are equal on every tick.
    #[serde(with = "trim")]
    #[schemars(with = "Vec<u64>")]
    pub command_tick: [u64; MAX_ROBOTS],
    /// Real time: the stages of that command's period (us, [`protocol::Stage`] order),
    /// from the deadline of its state to the step that applied it; 0 when held or in
    /// lockstep.
    #[serde(with = "trim")]
    #[schemars(with = "Vec<[f64; protocol::STAGES]>")]
    pub stage_us: [[f64; protocol::STAGES]; MAX_ROBOTS],
    /// The internal force and torque on the held object: this tick's, the run's largest,
    /// and their histograms (zero with the kinematic plant, which has no forces; then left
    /// out of the recording's JSON, which stays the size it was).
    #[serde(skip_serializing_if = "GraspForce::is_zero")]
    pub grasp_force: GraspForce,
    /// A physics engine's own state (MuJoCo), so that the state stays a complete
    /// checkpoint: a restarted plant resumes bit for bit. Empty for the kinematic plant
    /// (and then left out of the JSON).
    #[serde(skip_serializing_if = "PhysicsState::is_empty")]
    pub physics: PhysicsState,
}

/// [`PlantState::command_tick`] of a robot held without a command.
pub const NO_COMMAND: u64 = u64::MAX;

/// Velocity command for one robot, valid for one tick.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.Command.v2")]
#[serde(default)]
pub struct Command {
    /// Tick, sender sequence and epoch, send time (see [`Header`]); the tick is the one of
    /// the state the command was computed from.
    pub header: Header,
    /// Index of the robot in the mission.
    pub robot: u32,
    /// 1: a hold (zero velocity, sent when the tick's cooperation failed); while the
    /// object is held one arm's hold holds every arm at that tick.
    pub hold: u32,
    /// Joint velocities (rad/s).
    pub qdot: [f64; ARM_JOINTS],
    /// Vehicle velocity `[v; w]` in the vehicle frame (UVMS only).
    pub vehicle: [f64; 6],
    /// Real time, a cooperative tick: when the controller sent its request (monotonic ns;
    /// 0 otherwise).
    pub request_ns: u64,
    /// The answer's [`CoopVelocity::paired_ns`] (0 without an answer).
    pub paired_ns: u64,
    /// The answer's send stamp (0 without an answer).
    pub answer_ns: u64,
}

/// An arm's wish in a cooperative phase, after its first task-priority pass.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.CoopRequest.v1")]
#[serde(default)]
pub struct CoopRequest {
    /// Tick, sender sequence and epoch, send time (see [`Header`]).
    pub header: Header,
    /// Index of the requesting robot in the mission.
    pub robot: u32,
    /// Padding (zero).
    #[serde(skip)]
    pub _pad: u32,
    /// Object twist the arm would produce alone, `J_o qdot_nc`.
    pub xdot_nc: [f64; 6],
    /// The arm's reference object twist (its object-motion task).
    pub xref: [f64; 6],
    /// `H = J_o pinv(J_o)`, rows.
    pub h: [[f64; 6]; 6],
    /// Object position this arm implies (m, world).
    pub object_position: [f64; 3],
    /// Object orientation this arm implies, unit quaternion `[x, y, z, w]`.
    pub object_orientation: [f64; 4],
}

/// The coordinator's answer: one feasible object twist per robot.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.CoopVelocity.v3")]
#[serde(default)]
pub struct CoopVelocity {
    /// Tick, sender sequence and epoch, send time (see [`Header`]).
    pub header: Header,
    /// Feasible cooperative object twist per robot index.
    #[serde(with = "trim")]
    #[schemars(with = "Vec<[f64; 6]>")]
    pub xtilde: [[f64; 6]; MAX_ROBOTS],
    /// Cooperation weight `mu` per robot index.
    #[serde(with = "trim")]
    #[schemars(with = "Vec<f64>")]
    pub weights: [f64; MAX_ROBOTS],
    /// The weighted mean twist `xhat`.
    pub xhat: [f64; 6],
    /// 1 when every expected request arrived; 0 means "hold the object still".
    pub valid: u8,
    /// Padding (zero).
    #[serde(skip)]
    pub _pad: [u8; 7],
    /// When the coordinator had every arm's request of the tick (monotonic ns; 0 in the
    /// in-process simulation).
    pub paired_ns: u64,
}

/// The mission phase: which action runs, which ran before, and since when.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[type_name("tandem.MissionPhase.v1")]
#[serde(default)]
pub struct MissionPhase {
    /// Tick, sender sequence and epoch, send time (see [`Header`]).
    pub header: Header,
    /// Index of the current action.
    pub action: u32,
    /// Index of the previous action (equal to `action` at mission start).
    pub previous: u32,
    /// Tick at which the current action started.
    pub switch_tick: u64,
    /// 1 once the last action's condition holds.
    pub completed: u8,
    /// 1 once the object has been grasped.
    pub grasped: u8,
    /// Padding (zero).
    #[serde(skip)]
    pub _pad: [u8; 6],
    /// Tick at which each action started (`u64::MAX` for actions not reached yet).
    #[serde(with = "trim::unreached")]
    #[schemars(with = "Vec<u64>")]
    pub action_start_ticks: [u64; MAX_ACTIONS],
}

/// One task as a controller saw it this tick.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.TaskStatus.v1")]
#[serde(default)]
pub struct TaskStatus {
    /// Index in the mission's unified task list.
    pub task: u32,
    /// 1 when the task's goal condition holds (see the task kind).
    pub reached: u8,
    /// Padding (zero).
    #[serde(skip)]
    pub _pad: [u8; 3],
    /// Largest diagonal entry of the task's activation, transition factor included.
    pub activation: f64,
    /// The task's main error: distance (m), angle (rad) or scalar, by kind.
    pub error: f64,
    /// The task's angular error where it has one (rad).
    pub angle_error: f64,
    /// `error` of the last tick the task was active (its final error).
    pub last_active_error: f64,
    /// `angle_error` of the last tick the task was active (rad).
    pub last_active_angle_error: f64,
    /// 1 once the task has been active.
    pub was_active: u8,
    /// Padding (zero).
    #[serde(skip)]
    pub _pad2: [u8; 7],
}

/// What a controller did this tick.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.ControllerStatus.v2")]
#[serde(default)]
pub struct ControllerStatus {
    /// Tick, sender sequence and epoch, send time (see [`Header`]).
    pub header: Header,
    /// Index of the controller in the mission.
    pub controller: u32,
    /// The action it ran.
    pub action: u32,
    /// Tasks reported (the first `task_count` entries of `tasks`).
    pub task_count: u32,
    /// Padding (zero).
    #[serde(skip)]
    pub _pad: u32,
    /// Each task of the controller, in its priority order.
    #[serde(with = "trim")]
    #[schemars(with = "Vec<TaskStatus>")]
    pub tasks: [TaskStatus; MAX_TASKS],
    /// The tick stamped on the phase message this tick ran in (the phase owner's; before
    /// the owner's first, the one the plant followed in the state): with the header's
    /// tick (the state's) it names every input of the tick, so a replay never guesses.
    pub phase_tick: u64,
}

impl Default for MissionPhase {
    /// The first action, from tick 0.
    fn default() -> Self {
        let mut action_start_ticks = [u64::MAX; MAX_ACTIONS];
        action_start_ticks[0] = 0;
        Self {
            header: Header::default(),
            action: 0,
            previous: 0,
            switch_tick: 0,
            completed: 0,
            grasped: 0,
            _pad: [0; 6],
            action_start_ticks,
        }
    }
}

/// What happened to a process (supervisor) or a command (plant).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, JsonSchema)]
pub enum EventKind {
    /// A process created its ports and is ready.
    Ready = 1,
    /// A process was started.
    Started = 2,
    /// A process exited (`code` its exit code, `text` says how).
    Exited = 3,
    /// The supervisor started a process again after it exited or was killed as hung.
    Restarted = 4,
    /// The supervisor gave up on a crash-looping process.
    GaveUp = 5,
    /// The plant held a robot or changed a command (see the text).
    Fault = 6,
    /// The run is stopping.
    Shutdown = 7,
    /// Any other line worth keeping.
    Info = 8,
    /// Proof of life for the supervisor's hang watchdog (not recorded).
    Heartbeat = 9,
}

/// A number that is no [`EventKind`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0} is not an event kind")]
pub struct UnknownEventKind(pub u32);

impl TryFrom<u32> for EventKind {
    type Error = UnknownEventKind;

    fn try_from(v: u32) -> Result<Self, Self::Error> {
        use EventKind::*;
        Ok(match v {
            1 => Ready,
            2 => Started,
            3 => Exited,
            4 => Restarted,
            5 => GaveUp,
            6 => Fault,
            7 => Shutdown,
            8 => Info,
            9 => Heartbeat,
            n => return Err(UnknownEventKind(n)),
        })
    }
}

/// Text of a [`ProcessEvent`] (UTF-8, zero-padded).
pub const EVENT_TEXT: usize = 160;

/// A process or fault event, for the log and the supervisor.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("tandem.ProcessEvent.v1")]
pub struct ProcessEvent {
    /// Tick, sender sequence and epoch, send time (see [`Header`]).
    pub header: Header,
    /// One of [`EventKind`] as a number.
    pub kind: u32,
    /// OS process id, where it applies.
    pub pid: u32,
    /// Exit code, or the robot index for a fault.
    pub code: i32,
    /// Padding (zero).
    #[serde(skip)]
    pub _pad: u32,
    /// Who: `plant`, `controller.left`, `supervisor`, ...
    #[serde(serialize_with = "as_text")]
    #[schemars(with = "String")]
    pub process: [u8; 32],
    /// What happened, in words (UTF-8, zero-padded).
    #[serde(serialize_with = "as_text")]
    #[schemars(with = "String")]
    pub text: [u8; EVENT_TEXT],
}

impl ProcessEvent {
    /// An event with its strings (truncated to fit).
    pub fn new(kind: EventKind, process: &str, text: &str) -> Self {
        let mut e = Self {
            header: Header::default(),
            kind: kind as u32,
            pid: 0,
            code: 0,
            _pad: 0,
            process: [0; 32],
            text: [0; EVENT_TEXT],
        };
        copy_text(&mut e.process, process);
        copy_text(&mut e.text, text);
        e
    }

    /// A fault event of `process` at `tick` (a held robot, a silent peer, ...).
    pub fn fault(process: &str, tick: u64, text: &str) -> Self {
        let mut e = Self::new(EventKind::Fault, process, text);
        e.header.tick = tick;
        e
    }

    /// The kind, if the number is one.
    pub fn kind(&self) -> Result<EventKind, UnknownEventKind> {
        EventKind::try_from(self.kind)
    }

    /// Whether this is an event of `kind`.
    pub fn is(&self, kind: EventKind) -> bool {
        self.kind == kind as u32
    }

    /// The sender, if its name is a role.
    pub fn role(&self) -> Result<Role, ParseRoleError> {
        self.process_name().parse()
    }

    /// The process name.
    pub fn process_name(&self) -> &str {
        text_of(&self.process)
    }

    /// The text.
    pub fn text(&self) -> &str {
        text_of(&self.text)
    }
}

fn copy_text(dst: &mut [u8], src: &str) {
    let mut n = src.len().min(dst.len());
    while !src.is_char_boundary(n) {
        n -= 1;
    }
    dst[..n].copy_from_slice(&src.as_bytes()[..n]);
}

fn text_of(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    std::str::from_utf8(&bytes[..end]).unwrap_or("")
}

fn as_text<S: serde::Serializer, const N: usize>(bytes: &[u8; N], s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(text_of(bytes))
}

/// Timing of a real-time run, measured by the plant (published when it stops). Each p50 and
/// p99 is within 1 % of the exact one (a fixed-size histogram per series); counts and maxima
/// are exact.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.PlantTiming.v4")]
#[serde(default)]
pub struct PlantTiming {
    /// Tick, sender sequence and epoch, send time (see [`Header`]).
    pub header: Header,
    /// Ticks measured.
    pub ticks: u64,
    /// Tick lateness behind its absolute deadline (us): p50, p99, max.
    pub lateness_us: [f64; 3],
    /// Ticks whose step started more than one period late.
    pub deadline_misses: u64,
    /// Longest run of consecutive misses.
    pub longest_miss_run: u64,
    /// Per robot: state publish to command receipt (us): p50, p99, max.
    #[serde(with = "trim")]
    #[schemars(with = "Vec<[f64; 3]>")]
    pub latency_us: [[f64; 3]; MAX_ROBOTS],
    /// Per robot: commands that arrived after the plant had stepped on (stale).
    #[serde(with = "trim")]
    #[schemars(with = "Vec<u64>")]
    pub late_commands: [u64; MAX_ROBOTS],
    /// Per robot, per stage of the period ([`protocol::Stage`] order): p50, p99, max (us)
    /// over the commands applied.
    #[serde(with = "trim")]
    #[schemars(with = "Vec<[[f64; 3]; protocol::STAGES]>")]
    pub stages_us: [[[f64; 3]; protocol::STAGES]; MAX_ROBOTS],
    /// Per robot: steps in which it was held while the object was held (no complete
    /// tick of every arm's commands, or a hold among them).
    #[serde(with = "trim")]
    #[schemars(with = "Vec<u64>")]
    pub held_ticks: [u64; MAX_ROBOTS],
}

/// How far the logger has recorded: `header.tick` is the last plant state it wrote. The
/// lockstep plant paces itself on it so that a recording of a lockstep run is complete.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("tandem.LoggerProgress.v1")]
pub struct LoggerProgress {
    /// Tick, sender sequence and epoch, send time (see [`Header`]).
    pub header: Header,
}
