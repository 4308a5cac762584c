//! Topic names of the recording (one place).

/// The plant state of every tick.
pub const STATE: &str = "/plant/state";
/// The phase owner's mission phase.
pub const PHASE: &str = "/mission/phase";
/// The coordinator's cooperative velocities.
pub const COOP_VELOCITY: &str = "/coop/velocity";
/// The plant's timing statistics of a real-time run.
pub const TIMING: &str = "/plant/timing";
/// Process and fault events, as `foxglove.Log`.
pub const EVENTS: &str = "/events";
/// Frame transforms, as `foxglove.FrameTransforms`.
pub const TF: &str = "/tf";
/// The commands of robot `robot`.
pub fn command(robot: &str) -> String {
    format!("/command/{robot}")
}
/// The cooperation requests of robot `robot`.
pub fn request(robot: &str) -> String {
    format!("/coop/request/{robot}")
}
/// The statuses of controller `controller`.
pub fn status(controller: &str) -> String {
    format!("/controller/{controller}/status")
}
