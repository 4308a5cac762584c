//! Who sent each payload replay compares, from the topic table's publishers
//! (`Topology::publishers`): made once per run, asked once per message.

use tandem_messages::topics::{Msg, TopicId};
use tandem_messages::Role;
use tandem_missions::Mission;
use tandem_runtime::Topology;

/// Whether replay reads and compares the messages of `topic` (the table's `replayed`).
pub fn replays(topic: TopicId) -> bool {
    topic.info().replayed
}

/// The senders of a run's compared payloads.
pub struct Senders {
    /// Per topic (table order), its publishers in the run.
    publishers: Vec<Vec<Role>>,
    /// The controllers, in mission order (a status's index).
    controllers: Vec<Role>,
    /// Per robot (mission index), the controller that commands it.
    of_robot: Vec<Option<Role>>,
}

impl Senders {
    /// The senders of `mission`'s run.
    pub fn of(mission: &Mission) -> Self {
        let topo = Topology::of(mission);
        let of_robot = (0..mission.robots.len())
            .map(|r| topo.controllers().find(|c| topo.robots_of(c).contains(&r)))
            .map(|c| c.cloned())
            .collect();
        Self {
            publishers: TopicId::ALL.iter().map(|&t| topo.publishers(t)).collect(),
            controllers: topo.controller_roles(),
            of_robot,
        }
    }

    /// The process that sent `m` (None: not a payload replay compares): its topic's one
    /// publisher, or else the controller of its robot, or of its controller index.
    pub fn of_msg(&self, m: Msg<'_>) -> Option<&Role> {
        self.of_parts(m.topic(), m.robot(), m.controller())
    }

    /// The process that sent a message of `topic` about `robot` or `controller` (see
    /// [`Senders::of_msg`]).
    pub fn of_parts(
        &self,
        topic: TopicId,
        robot: Option<u32>,
        controller: Option<u32>,
    ) -> Option<&Role> {
        if !replays(topic) {
            return None;
        }
        if let [one] = self.publishers[topic as usize].as_slice() {
            return Some(one);
        }
        if let Some(robot) = robot {
            return self.of_robot.get(robot as usize)?.as_ref();
        }
        self.controllers.get(controller? as usize)
    }
}
