//! The one registry of a run's processes: roles, order, phase owner, and who wakes whom.

use tandem_bus::TopicId;
use tandem_messages::Role;
use tandem_missions::{Control, Mission};

/// The processes of a distributed run of a mission.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topology {
    /// Every controller, with the robots (indices) it commands, in mission order.
    controllers: Vec<(Role, Vec<usize>)>,
    /// Per-robot control: a coordinator runs, and owns the mission phase.
    coordinator: bool,
}

impl Topology {
    /// The processes that run `mission`.
    pub fn of(mission: &Mission) -> Self {
        Self {
            controllers: mission
                .controllers()
                .into_iter()
                .map(|c| (Role::controller(c.name), c.robots))
                .collect(),
            coordinator: mission.control == Control::PerRobot,
        }
    }

    /// The controllers' roles, in mission order (a status's `controller` index).
    pub fn controllers(&self) -> impl Iterator<Item = &Role> {
        self.controllers.iter().map(|(r, _)| r)
    }

    /// The controllers' roles, collected.
    pub fn controller_roles(&self) -> Vec<Role> {
        self.controllers().cloned().collect()
    }

    /// Whether a coordinator runs.
    pub fn has_coordinator(&self) -> bool {
        self.coordinator
    }

    /// Who decides the mission phase: the coordinator, or else the one controller.
    pub fn phase_owner(&self) -> Role {
        if self.coordinator {
            Role::Coordinator
        } else {
            self.controllers[0].0.clone()
        }
    }

    /// The robots a process commands (every robot for the plant; none for the others).
    pub fn robots_of(&self, role: &Role) -> Vec<usize> {
        match role {
            Role::Plant => self
                .controllers
                .iter()
                .flat_map(|(_, r)| r.clone())
                .collect(),
            _ => self
                .controllers
                .iter()
                .find(|(r, _)| r == role)
                .map(|(_, robots)| robots.clone())
                .unwrap_or_default(),
        }
    }

    /// The supervised processes in start order: the logger records from the first
    /// message, the plant starts the clock.
    pub fn start_order(&self, record: bool) -> Vec<Role> {
        let mut v = Vec::new();
        if record {
            v.push(Role::Logger);
        }
        if self.coordinator {
            v.push(Role::Coordinator);
        }
        v.extend(self.controllers().cloned());
        v.push(Role::Plant);
        v
    }

    /// The stop order: the plant first (the robots stop moving), the logger last (it
    /// records everything before it).
    pub fn stop_order(&self, record: bool) -> Vec<Role> {
        let mut v = self.start_order(record);
        v.reverse();
        if let Some(i) = v.iter().position(|r| *r == Role::Logger) {
            let logger = v.remove(i);
            v.push(logger);
        }
        v
    }

    /// Processes that wait on a wake-up service (all but the logger, which polls; the
    /// supervisor is woken by events).
    pub fn woken(&self) -> Vec<Role> {
        let mut v = vec![Role::Plant];
        v.extend(self.controllers().cloned());
        if self.coordinator {
            v.push(Role::Coordinator);
        }
        v.push(Role::Supervisor);
        v
    }

    /// Whom a publisher on `topic` wakes after each sample.
    pub fn wakes(&self, topic: TopicId) -> Vec<Role> {
        let coordinator = || {
            if self.coordinator {
                vec![Role::Coordinator]
            } else {
                Vec::new()
            }
        };
        match topic {
            TopicId::State | TopicId::Velocity => self.controller_roles(),
            TopicId::Command | TopicId::Restore | TopicId::Progress => vec![Role::Plant],
            TopicId::Phase => {
                let mut v = self.controller_roles();
                v.push(Role::Plant);
                v
            }
            TopicId::Request | TopicId::Status => coordinator(),
            // Ready, heartbeats, faults, the plant's end: the supervisor acts on them.
            TopicId::Events => vec![Role::Supervisor],
            TopicId::Timing => Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn topology(coordinator: bool) -> Topology {
        let controllers = if coordinator {
            vec![
                (Role::controller("left"), vec![0]),
                (Role::controller("right"), vec![1]),
            ]
        } else {
            vec![(Role::controller("central"), vec![0, 1])]
        };
        Topology {
            controllers,
            coordinator,
        }
    }

    #[test]
    fn the_logger_starts_first_and_stops_last_the_plant_starts_last_and_stops_first() {
        let t = topology(true);
        let start: Vec<String> = t.start_order(true).iter().map(Role::to_string).collect();
        assert_eq!(
            start,
            [
                "logger",
                "coordinator",
                "controller.left",
                "controller.right",
                "plant"
            ]
        );
        let stop: Vec<String> = t.stop_order(true).iter().map(Role::to_string).collect();
        assert_eq!(
            stop,
            [
                "plant",
                "controller.right",
                "controller.left",
                "coordinator",
                "logger"
            ]
        );
        assert!(!t.start_order(false).contains(&Role::Logger));
    }

    #[test]
    fn the_phase_owner_is_the_coordinator_or_the_one_controller() {
        assert_eq!(topology(true).phase_owner(), Role::Coordinator);
        assert_eq!(topology(false).phase_owner(), Role::controller("central"));
    }

    #[test]
    fn publishers_wake_exactly_their_consumers() {
        let t = topology(true);
        assert_eq!(t.wakes(TopicId::Command), [Role::Plant]);
        assert_eq!(t.wakes(TopicId::Request), [Role::Coordinator]);
        assert_eq!(t.wakes(TopicId::Phase).len(), 3);
        assert!(topology(false).wakes(TopicId::Status).is_empty());
        assert!(!t.woken().contains(&Role::Logger));
        assert_eq!(t.wakes(TopicId::Events), [Role::Supervisor]);
        assert_eq!(t.robots_of(&Role::controller("right")), [1]);
        assert_eq!(t.robots_of(&Role::Plant), [0, 1]);
    }
}
