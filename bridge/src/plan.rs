//! Which services cross the host boundary, in which direction, and what wakes the bridge
//! for each outgoing one: derived from the run's [`Topology`] (who publishes what, who
//! reads what) and the deployment (who runs where).

use tandem_bus::TopicId;
use tandem_deploy::Deploy;
use tandem_messages::Role;
use tandem_runtime::Topology;

/// Outgoing topics woken together: the bridge listens on the wake service of `listen`
/// (a consumer on another host, whose wake service here nobody else listens on, or this
/// host's supervisor, as a second listener) and drains `topics` when woken.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Lane {
    /// Whose wake service the bridge listens on.
    pub listen: Role,
    /// The outgoing topics it drains then.
    pub topics: Vec<TopicId>,
}

/// What the bridge of one host forwards.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    /// This host.
    pub host: String,
    /// The other hosts (their bridges are its peers).
    pub peers: Vec<String>,
    /// Outgoing topics, by the wake-up they ride on.
    pub lanes: Vec<Lane>,
    /// Incoming topics, each with the local processes its republished samples wake.
    pub incoming: Vec<(TopicId, Vec<Role>)>,
}

/// A host the deployment does not have.
#[derive(Debug, thiserror::Error)]
#[error("the deployment has no host `{host}` (its hosts: {known})")]
pub struct PlanError {
    /// The name asked for.
    pub host: String,
    /// The deployment's hosts.
    pub known: String,
}

/// What a host's supervisor reads: everything it follows on the plant's host (the summary
/// is written there); elsewhere the state (fault injection at simulated times, the
/// status line) and the events (its children's, and the plant's end of the run).
fn supervisor_reads(topic: TopicId, plant_host: bool) -> bool {
    match topic {
        TopicId::State | TopicId::Events => true,
        TopicId::Phase | TopicId::Status | TopicId::Timing | TopicId::Progress => plant_host,
        _ => false,
    }
}

impl Plan {
    /// The plan of `host` for the run of `topology` deployed as `deploy`.
    pub fn of(topology: &Topology, deploy: &Deploy, host: &str) -> Result<Plan, PlanError> {
        if deploy.host(host).is_none() {
            let known: Vec<&str> = deploy.hosts.iter().map(|h| h.name.as_str()).collect();
            return Err(PlanError {
                host: host.to_string(),
                known: known.join(", "),
            });
        }
        let on = |role: &Role, h: &str| match role {
            Role::Supervisor | Role::Bridge => true,
            r => deploy.host_of(r).is_some_and(|x| x.name == h),
        };
        let plant_host = deploy.plant_host().name.clone();
        // Whether a process of host `h` (its supervisor included) reads `topic`.
        let read_on = |topic: TopicId, h: &str| {
            topology.consumers(topic).iter().any(|r| on(r, h))
                || supervisor_reads(topic, h == plant_host)
        };
        let peers: Vec<String> = deploy
            .hosts
            .iter()
            .map(|h| h.name.clone())
            .filter(|h| h != host)
            .collect();
        let mut lanes: Vec<Lane> = Vec::new();
        let mut incoming = Vec::new();
        // The restore goes from the plant's supervisor to the plant, on one host.
        for topic in TopicId::ALL
            .iter()
            .copied()
            .filter(|t| *t != TopicId::Restore)
        {
            let publishers = topology.publishers(topic);
            let here = |r: &Role| on(r, host);
            let sent_here = publishers.iter().any(here);
            let read_elsewhere = peers.iter().any(|p| read_on(topic, p));
            if sent_here && read_elsewhere {
                let listen = outgoing_wake(topology, topic, host, &peers, &on);
                match lanes.iter_mut().find(|l| l.listen == listen) {
                    Some(l) => l.topics.push(topic),
                    None => lanes.push(Lane {
                        listen,
                        topics: vec![topic],
                    }),
                }
            }
            let sent_elsewhere = peers
                .iter()
                .any(|p| publishers.iter().any(|r| r != &Role::Bridge && on(r, p)));
            if sent_elsewhere && read_on(topic, host) {
                let wakes = topology.wakes(topic).into_iter().filter(here).collect();
                incoming.push((topic, wakes));
            }
        }
        Ok(Plan {
            host: host.to_string(),
            peers,
            lanes,
            incoming,
        })
    }
}

/// The wake-up an outgoing `topic` rides on: the wake service of a consumer it wakes on
/// another host (here, only the bridge listens on it), else this host's supervisor's.
fn outgoing_wake(
    topology: &Topology,
    topic: TopicId,
    host: &str,
    peers: &[String],
    on: &impl Fn(&Role, &str) -> bool,
) -> Role {
    topology
        .wakes(topic)
        .into_iter()
        .find(|r| !on(r, host) && peers.iter().any(|p| on(r, p)))
        .unwrap_or(Role::Supervisor)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEPLOY: &str = include_str!("../../configs/deploy/two_hosts.toml");

    fn plan(host: &str) -> Plan {
        let mission = tandem_testkit::mission("cooperative");
        let deploy = Deploy::parse(DEPLOY, "two_hosts.toml").unwrap();
        Plan::of(&Topology::of(&mission), &deploy, host).unwrap()
    }

    fn lane<'a>(p: &'a Plan, role: &Role) -> &'a [TopicId] {
        &p.lanes.iter().find(|l| &l.listen == role).unwrap().topics
    }

    #[test]
    fn the_plant_host_sends_what_the_right_arm_reads_and_the_end_of_the_run() {
        use TopicId::*;
        let p = plan("base");
        assert_eq!(p.peers, ["right"]);
        // The right controller wakes on state, phase and cooperative velocity: the bridge
        // listens on its wake service (nobody else does on this host).
        let right = Role::controller("right");
        assert_eq!(lane(&p, &right), [State, Velocity, Phase]);
        // Events (the plant's end) wake the supervisor: the bridge listens with it.
        assert_eq!(lane(&p, &Role::Supervisor), [Events]);
        assert_eq!(p.lanes.len(), 2);
        let incoming: Vec<TopicId> = p.incoming.iter().map(|(t, _)| *t).collect();
        assert_eq!(incoming, [Command, Request, Status, Events]);
        let wakes = |t| p.incoming.iter().find(|(x, _)| *x == t).unwrap().1.clone();
        assert_eq!(wakes(Command), [Role::Plant]);
        assert_eq!(wakes(Request), [Role::Coordinator]);
        assert_eq!(wakes(Events), [Role::Supervisor]);
    }

    #[test]
    fn the_arm_host_sends_its_commands_requests_statuses_and_events() {
        use TopicId::*;
        let p = plan("right");
        assert_eq!(lane(&p, &Role::Plant), [Command]);
        assert_eq!(lane(&p, &Role::Coordinator), [Request, Status]);
        assert_eq!(lane(&p, &Role::Supervisor), [Events]);
        let incoming: Vec<TopicId> = p.incoming.iter().map(|(t, _)| *t).collect();
        // Not the timing, the logger's progress, statuses: nobody reads them here.
        assert_eq!(incoming, [State, Velocity, Phase, Events]);
        let wakes = |t| p.incoming.iter().find(|(x, _)| *x == t).unwrap().1.clone();
        assert_eq!(wakes(State), [Role::controller("right")]);
        assert_eq!(wakes(Phase), [Role::controller("right")]);
    }

    #[test]
    fn an_unknown_host_is_an_error_naming_the_hosts() {
        let mission = tandem_testkit::mission("cooperative");
        let deploy = Deploy::parse(DEPLOY, "two_hosts.toml").unwrap();
        let e = Plan::of(&Topology::of(&mission), &deploy, "left").unwrap_err();
        assert_eq!(
            e.to_string(),
            "the deployment has no host `left` (its hosts: base, right)"
        );
    }
}
