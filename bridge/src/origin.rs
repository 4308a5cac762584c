//! Who may say what. A peer host sends only what its own processes publish: the topics its
//! plan sends, commands and requests of the arms its controllers drive, statuses of those
//! controllers. The access control lets a host put only on its own keys (its certificate's
//! name); this keeps it from speaking for another host's arm on them, whether it is broken
//! or compromised.

use tandem_bus::TopicId;
use tandem_deploy::Deploy;
use tandem_runtime::Topology;

use crate::{Plan, PlanError};

/// What one peer host may send.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Origin {
    /// The host.
    pub host: String,
    /// The topics it sends (its plan's outgoing ones).
    pub topics: Vec<TopicId>,
    /// The robots its controllers drive.
    pub robots: Vec<u32>,
    /// Its controllers, as indexes of the run's.
    pub controllers: Vec<u32>,
}

impl Origin {
    /// What `host` may send in the run of `topology` deployed as `deploy`.
    pub fn of(topology: &Topology, deploy: &Deploy, host: &str) -> Result<Self, PlanError> {
        let plan = Plan::of(topology, deploy, host)?;
        let on_host = |r| deploy.host_of(r).is_some_and(|h| h.name == host);
        let mut robots = Vec::new();
        let mut controllers = Vec::new();
        for (i, c) in topology.controllers().enumerate() {
            if on_host(c) {
                controllers.push(i as u32);
                robots.extend(topology.robots_of(c).into_iter().map(|r| r as u32));
            }
        }
        Ok(Self {
            host: host.to_string(),
            topics: plan.lanes.iter().flat_map(|l| l.topics.clone()).collect(),
            robots,
            controllers,
        })
    }

    /// Whether a sample of `topic` about `robot` or `controller` (if it is about one) can
    /// come from this host.
    pub fn admits(&self, topic: TopicId, robot: Option<u32>, controller: Option<u32>) -> bool {
        self.topics.contains(&topic)
            && robot.is_none_or(|r| self.robots.contains(&r))
            && controller.is_none_or(|c| self.controllers.contains(&c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEPLOY: &str = include_str!("../../configs/deploy/two_hosts.toml");

    fn origin(host: &str) -> Origin {
        let mission = tandem_testkit::mission("cooperative");
        let deploy = Deploy::parse(DEPLOY, "two_hosts.toml").unwrap();
        Origin::of(&Topology::of(&mission), &deploy, host).unwrap()
    }

    #[test]
    fn the_arm_host_speaks_for_its_own_arm_and_controller_only() {
        use TopicId::*;
        let right = origin("right");
        assert_eq!(
            (right.robots.as_slice(), right.controllers.as_slice()),
            (&[1][..], &[1][..])
        );
        assert!(right.admits(Command, Some(1), None));
        assert!(
            !right.admits(Command, Some(0), None),
            "the left arm is base's"
        );
        assert!(right.admits(Request, Some(1), None));
        assert!(!right.admits(Request, Some(0), None));
        assert!(right.admits(Status, None, Some(1)));
        assert!(!right.admits(Status, None, Some(0)));
        assert!(right.admits(Events, None, None));
        assert!(!right.admits(State, None, None), "the plant is on base");
    }

    #[test]
    fn the_plant_host_sends_the_state_and_no_arm_of_the_other_host() {
        use TopicId::*;
        let base = origin("base");
        assert!(base.admits(State, None, None));
        assert!(base.admits(Phase, None, None));
        assert!(
            !base.admits(Command, Some(1), None),
            "base sends no command across"
        );
    }
}
