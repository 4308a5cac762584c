//! Channel names of the recording, read from the topic table
//! (`tandem_messages::topics`), plus the ones the recorder derives (`/tf`).

use tandem_messages::topics::{Channel, TopicId};

/// The name of a topic recorded on one channel (a compile error for any other).
const fn one(topic: TopicId) -> &'static str {
    match topic.info().channel {
        Channel::One(name) => name,
        _ => panic!("not a topic of one channel"),
    }
}

/// The channel of `topic` for robot or controller `who`.
fn of(topic: TopicId, who: &str) -> String {
    topic.info().channel.name(who).unwrap_or_default()
}

/// The plant state of every tick.
pub const STATE: &str = one(TopicId::State);
/// The phase owner's mission phase.
pub const PHASE: &str = one(TopicId::Phase);
/// The coordinator's cooperative velocities.
pub const COOP_VELOCITY: &str = one(TopicId::Velocity);
/// The plant's timing statistics of a real-time run.
pub const TIMING: &str = one(TopicId::Timing);
/// Process and fault events, as `foxglove.Log`.
pub const EVENTS: &str = one(TopicId::Events);
/// Frame transforms, as `foxglove.FrameTransforms` (derived from each state).
pub const TF: &str = "/tf";
/// The commands of robot `robot`.
pub fn command(robot: &str) -> String {
    of(TopicId::Command, robot)
}
/// The cooperation requests of robot `robot`.
pub fn request(robot: &str) -> String {
    of(TopicId::Request, robot)
}
/// The statuses of controller `controller`.
pub fn status(controller: &str) -> String {
    of(TopicId::Status, controller)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_recorded_names_are_the_tables() {
        assert_eq!(STATE, "/plant/state");
        assert_eq!(EVENTS, "/events");
        assert_eq!(command("left"), "/command/left");
        assert_eq!(request("right"), "/coop/request/right");
        assert_eq!(status("central"), "/controller/central/status");
    }
}
