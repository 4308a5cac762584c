//! Channel names of the recording, read from the topic table
//! (`tandem_messages::topics`), plus the ones the recorder derives (`/tf`).
//!
//! [`Names`] gives a run's channel of any message, and the topic of a channel back;
//! [`parse`] reads a channel without knowing the run's names.

use tandem_messages::topics::{Channel, Msg, TopicId};
use tandem_missions::Mission;

/// The name of a topic recorded on one channel (a compile error for any other).
const fn one(topic: TopicId) -> &'static str {
    match topic.info().channel {
        Channel::One(name) => name,
        _ => panic!("not a topic of one channel"),
    }
}

/// The plant state of every tick.
pub const STATE: &str = one(TopicId::State);
/// Process and fault events, as `foxglove.Log`.
pub const EVENTS: &str = one(TopicId::Events);
/// Frame transforms, as `foxglove.FrameTransforms` (derived from the states).
pub const TF: &str = "/tf";
/// The still parts of the 3D view, as one `foxglove.SceneUpdate` (see `scene`).
pub const SCENE: &str = "/scene";
/// The recording's `/tf` holds at most one transform set per this much simulated time
/// (100 Hz): a 3D view needs no more, and every link at 1 kHz would double the file.
pub const TF_PERIOD_NS: u64 = 10_000_000;

/// The topic of a recorded `channel`, and the robot or controller it is of (`""` for a
/// topic of one channel); None for a channel of no topic (`/tf`, an unknown one).
pub fn parse(channel: &str) -> Option<(TopicId, &str)> {
    TopicId::ALL
        .iter()
        .find_map(|&t| t.info().channel.who(channel).map(|who| (t, who)))
}

/// The recorded channels of one run: each topic's, for each of its robots or
/// controllers (by mission index).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Names {
    robots: Vec<String>,
    controllers: Vec<String>,
    /// Per topic (table order), the channel of each robot or controller: made once, so
    /// that naming a message allocates nothing.
    channels: Vec<Vec<String>>,
}

impl Names {
    /// The channels of a run of `robots` and `controllers` (names, by mission index).
    pub fn new(robots: Vec<String>, controllers: Vec<String>) -> Self {
        let channels = TopicId::ALL
            .iter()
            .map(|t| {
                let channel = t.info().channel;
                let of = |who: &[String]| -> Vec<String> {
                    who.iter().filter_map(|w| channel.name(w)).collect()
                };
                match channel {
                    Channel::One(name) => vec![name.to_string()],
                    Channel::PerRobot(_) => of(&robots),
                    Channel::PerController(..) => of(&controllers),
                    Channel::None => Vec::new(),
                }
            })
            .collect();
        Self {
            robots,
            controllers,
            channels,
        }
    }

    /// The channels of a run of `mission`.
    pub fn of(mission: &Mission) -> Self {
        Self::new(
            mission.robots.iter().map(|r| r.name.clone()).collect(),
            mission.controllers().into_iter().map(|c| c.name).collect(),
        )
    }

    /// The channel `msg` is recorded on (None: its topic is not recorded, or its robot or
    /// controller is none of the run's).
    pub fn channel(&self, msg: Msg<'_>) -> Option<&str> {
        let topic = msg.topic();
        let who = match topic.info().channel {
            Channel::PerRobot(_) => msg.robot()?,
            Channel::PerController(..) => msg.controller()?,
            Channel::One(_) | Channel::None => 0,
        };
        self.channels[topic as usize]
            .get(who as usize)
            .map(String::as_str)
    }

    /// Every channel of the run with its topic, in the table's order.
    pub fn channels(&self) -> impl Iterator<Item = (TopicId, &str)> {
        TopicId::ALL.iter().flat_map(|&t| {
            self.channels[t as usize]
                .iter()
                .map(move |c| (t, c.as_str()))
        })
    }

    /// The topic recorded on `channel` (None: no channel of this run).
    pub fn topic(&self, channel: &str) -> Option<TopicId> {
        let (topic, who) = parse(channel)?;
        let known = match topic.info().channel {
            Channel::PerRobot(_) => self.robots.iter().any(|r| r == who),
            Channel::PerController(..) => self.controllers.iter().any(|c| c == who),
            Channel::One(_) | Channel::None => true,
        };
        known.then_some(topic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::topics::{COMMAND, COOP_REQUEST, LOGGER_PROGRESS, PLANT_STATE, STATUS};
    use tandem_messages::{Command, ControllerStatus, CoopRequest, LoggerProgress, PlantState};

    fn names() -> Names {
        Names::new(vec!["left".into(), "right".into()], vec!["central".into()])
    }

    #[test]
    fn the_recorded_names_are_the_tables() {
        assert_eq!(STATE, "/plant/state");
        assert_eq!(EVENTS, "/events");
    }

    #[test]
    fn a_message_is_recorded_on_the_channel_of_its_robot_or_controller() {
        let n = names();
        let right = Command {
            robot: 1,
            ..Command::default()
        };
        assert_eq!(n.channel(COMMAND.msg(&right)), Some("/command/right"));
        let left = CoopRequest::default();
        assert_eq!(
            n.channel(COOP_REQUEST.msg(&left)),
            Some("/coop/request/left")
        );
        let status = ControllerStatus::default();
        assert_eq!(
            n.channel(STATUS.msg(&status)),
            Some("/controller/central/status")
        );
        let state = PlantState::default();
        assert_eq!(n.channel(PLANT_STATE.msg(&state)), Some(STATE));
        // Not recorded, or of no robot of the run.
        let progress = LoggerProgress::default();
        assert_eq!(n.channel(LOGGER_PROGRESS.msg(&progress)), None);
        let third = Command {
            robot: 2,
            ..Command::default()
        };
        assert_eq!(n.channel(COMMAND.msg(&third)), None);
    }

    #[test]
    fn a_channel_reads_back_as_its_topic() {
        let n = names();
        for (topic, channel) in n.channels() {
            assert_eq!(n.topic(channel), Some(topic), "{channel}");
        }
        assert_eq!(
            n.channels().count(),
            10,
            "5 single, 2 + 2 per robot, 1 status"
        );
        assert_eq!(n.topic("/command/third"), None);
        assert_eq!(n.topic(TF), None);
        assert_eq!(
            parse("/controller/left/status"),
            Some((TopicId::Status, "left"))
        );
        assert_eq!(parse("/coop/velocity"), Some((TopicId::Velocity, "")));
        assert_eq!(parse("/nothing"), None);
    }
}
