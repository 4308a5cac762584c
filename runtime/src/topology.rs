//! The one registry of a run's processes: roles, order, phase owner, and who wakes whom.

use tandem_bus::Limits;
use tandem_messages::topics::{Party, TopicId};
use tandem_messages::{Role, Sizes};
use tandem_missions::{Control, Mission};

/// The processes of a distributed run of a mission.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topology {
    /// Every controller, with the robots (indices) it commands, in mission order.
    controllers: Vec<(Role, Vec<usize>)>,
    /// Per-robot control: a coordinator runs, and owns the mission phase.
    coordinator: bool,
    /// Deployed across hosts: the processes of this host (its supervisor starts only
    /// these, and its bridge).
    host: Option<Vec<Role>>,
    /// What the indexes of the run's messages must fit.
    sizes: Sizes,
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
            host: None,
            sizes: Sizes {
                robots: mission.robots.len(),
                controllers: mission.controllers().len(),
                actions: mission.actions.len(),
                tasks: mission.tasks.len(),
                ticks: mission.last_tick(),
            },
        }
    }

    /// The sizes the indexes of the run's messages must fit.
    pub fn sizes(&self) -> Sizes {
        self.sizes
    }

    /// The same run seen from one host of a deployment that runs `local`: its supervisor
    /// starts those and a bridge (the rest of the registry is the whole run's).
    pub fn on_host(mut self, local: Vec<Role>) -> Self {
        self.host = Some(local);
        self
    }

    /// The processes of this host (every process when the run is on one host).
    pub fn is_local(&self, role: &Role) -> bool {
        match (&self.host, role) {
            (None, _) | (Some(_), Role::Supervisor | Role::Bridge) => true,
            (Some(local), r) => local.contains(r),
        }
    }

    /// The roles a party of the topic table stands for in this run.
    fn expand(&self, parties: &[Party]) -> Vec<Role> {
        let mut v = Vec::new();
        for party in parties {
            match party {
                Party::Plant => v.push(Role::Plant),
                Party::Controllers => v.extend(self.controllers().cloned()),
                Party::Coordinator if self.coordinator => v.push(Role::Coordinator),
                Party::Coordinator => {}
                Party::PhaseOwner => v.push(self.phase_owner()),
                Party::Logger => v.push(Role::Logger),
                Party::Supervisor => v.push(Role::Supervisor),
                Party::Processes => v.extend(self.start_order_all(true)),
            }
        }
        v
    }

    /// Who publishes `topic` (the topic table's `from`: the supervisor publishes events
    /// and the restore; every process its events).
    pub fn publishers(&self, topic: TopicId) -> Vec<Role> {
        self.expand(topic.info().from)
    }

    /// Which processes read `topic` (the table's `to`; the supervisor aside: it reads what
    /// it follows on every host). The logger reads every recorded topic.
    pub fn consumers(&self, topic: TopicId) -> Vec<Role> {
        self.expand(topic.info().to)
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
    /// A bridge carries the commands of the controllers on the other side of the link from
    /// the plant: those robots.
    pub fn robots_of(&self, role: &Role) -> Vec<usize> {
        match role {
            Role::Bridge => {
                let plant_here = self.is_local(&Role::Plant);
                self.controllers
                    .iter()
                    .filter(|(r, _)| self.is_local(r) != plant_here)
                    .flat_map(|(_, r)| r.clone())
                    .collect()
            }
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
    ///
    /// On one host of a deployment: the processes of that host, its bridge after the
    /// logger (so that it stops after every other process but the logger).
    pub fn start_order(&self, record: bool) -> Vec<Role> {
        let all = self.start_order_all(record);
        let Some(local) = &self.host else {
            return all;
        };
        let mut v: Vec<Role> = all.into_iter().filter(|r| local.contains(r)).collect();
        let at = usize::from(v.first() == Some(&Role::Logger));
        v.insert(at, Role::Bridge);
        v
    }

    /// Every process of the run in start order, whichever host runs it.
    fn start_order_all(&self, record: bool) -> Vec<Role> {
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

    /// Processes that wait on a wake-up service: those some topic wakes (all but the
    /// logger, which polls; the supervisor is woken by events).
    pub fn woken(&self) -> Vec<Role> {
        let mut all = vec![Role::Plant];
        all.extend(self.controllers().cloned());
        all.extend([Role::Coordinator, Role::Logger, Role::Supervisor]);
        let woken: Vec<Role> = TopicId::ALL.iter().flat_map(|&t| self.wakes(t)).collect();
        all.retain(|r| woken.contains(r));
        all
    }

    /// The ports and nodes the run's services need room for, with `observers` observers:
    /// the busiest topic's publishers and readers (the supervisor and a bridge read
    /// beside the table's consumers), every process with its supervisor and a bridge.
    pub fn limits(&self, observers: usize) -> Limits {
        let most = |f: &dyn Fn(TopicId) -> usize| TopicId::ALL.iter().map(|&t| f(t)).max();
        let publishers = most(&|t| self.publishers(t).len()).unwrap_or(0);
        let readers = most(&|t| self.consumers(t).len()).unwrap_or(0) + 2;
        let processes = self.start_order_all(true).len() + 2;
        Limits::of(publishers, readers, processes, observers)
    }

    /// Whom a publisher on `topic` wakes after each sample (the table's `wakes`).
    pub fn wakes(&self, topic: TopicId) -> Vec<Role> {
        self.expand(topic.info().wakes)
    }
}

/// A run of two robots for the crate's tests: per-robot control with a coordinator, or
/// one central controller.
#[cfg(test)]
pub(crate) fn topology(coordinator: bool) -> Topology {
    let controllers = if coordinator {
        vec![
            (Role::controller("left"), vec![0]),
            (Role::controller("right"), vec![1]),
        ]
    } else {
        vec![(Role::controller("central"), vec![0, 1])]
    };
    let sizes = Sizes {
        robots: 2,
        controllers: controllers.len(),
        actions: 3,
        tasks: 10,
        ticks: 10_000,
    };
    Topology {
        controllers,
        coordinator,
        host: None,
        sizes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn a_host_of_a_deployment_starts_its_own_processes_and_its_bridge() {
        let base = topology(true).on_host(vec![
            Role::Plant,
            Role::Coordinator,
            Role::Logger,
            Role::controller("left"),
        ]);
        let names = |v: Vec<Role>| v.iter().map(Role::to_string).collect::<Vec<_>>();
        assert_eq!(
            names(base.start_order(true)),
            [
                "logger",
                "bridge",
                "coordinator",
                "controller.left",
                "plant"
            ]
        );
        assert_eq!(
            names(base.stop_order(true)),
            [
                "plant",
                "controller.left",
                "coordinator",
                "bridge",
                "logger"
            ]
        );
        let right = topology(true).on_host(vec![Role::controller("right")]);
        assert_eq!(
            names(right.start_order(true)),
            ["bridge", "controller.right"]
        );
        assert_eq!(
            names(right.stop_order(false)),
            ["controller.right", "bridge"]
        );
        assert!(right.is_local(&Role::Supervisor) && !right.is_local(&Role::Plant));
        // The registry of the whole run is unchanged.
        assert_eq!(right.wakes(TopicId::State).len(), 2);
        // Either bridge carries the right arm's commands to the plant.
        assert_eq!(right.robots_of(&Role::Bridge), [1]);
        assert_eq!(base.robots_of(&Role::Bridge), [1]);
        assert!(topology(true).robots_of(&Role::Bridge).is_empty());
    }

    #[test]
    fn publishers_and_consumers_follow_the_process_table() {
        let t = topology(true);
        assert_eq!(t.publishers(TopicId::Command).len(), 2);
        assert_eq!(t.publishers(TopicId::Phase), [Role::Coordinator]);
        assert!(t.consumers(TopicId::Command).contains(&Role::Plant));
        assert!(t
            .consumers(TopicId::Velocity)
            .contains(&Role::controller("right")));
        assert!(t.consumers(TopicId::Status).contains(&Role::Coordinator));
        assert_eq!(t.consumers(TopicId::Progress), [Role::Plant]);
        assert!(topology(false).consumers(TopicId::Request) == [Role::Logger]);
        assert!(t.publishers(TopicId::Events).contains(&Role::Supervisor));
    }
}
