//! The run's registry (`Topology`, derived from the topic table) agrees with what every
//! process opens (each node's `Spec`), for every shipped mission: a consumer the table
//! forgets would never be woken, a publisher it forgets would wake no one.

use std::collections::BTreeSet;

use tandem_bus::TopicId;
use tandem_controller::ControllerNode;
use tandem_coordinator::CoordinatorNode;
use tandem_logger::Logger;
use tandem_messages::Role;
use tandem_missions::Mission;
use tandem_plant::{PlantNode, PlantOptions};
use tandem_recording::Recorder;
use tandem_runtime::{Mode, Process, Spec, Topology};

use crate::common::config;

/// The topics `role` reads and publishes according to the registry (every process
/// publishes events: ready and heartbeats).
fn registry(t: &Topology, role: &Role) -> (BTreeSet<TopicId>, BTreeSet<TopicId>) {
    let reads = TopicId::ALL
        .iter()
        .copied()
        .filter(|&x| t.consumers(x).contains(role))
        .collect();
    let publishes = TopicId::ALL
        .iter()
        .copied()
        .filter(|&x| t.publishers(x).contains(role))
        .collect();
    (reads, publishes)
}

/// What a node opens: its inputs, and its outputs with the events topic that the runtime
/// always opens.
fn opened(spec: &Spec) -> (BTreeSet<TopicId>, BTreeSet<TopicId>) {
    let mut outputs: BTreeSet<TopicId> = spec.outputs.iter().copied().collect();
    outputs.insert(TopicId::Events);
    (spec.inputs.iter().copied().collect(), outputs)
}

fn specs(mission: &Mission, mode: Mode, dir: &std::path::Path) -> Vec<Spec> {
    // The plant as a restart with a recording sees it: every input it may have.
    let options = PlantOptions {
        mode,
        resume: true,
        paced_by_logger: true,
        timed: true,
    };
    let mut v = vec![PlantNode::new(mission, options).unwrap().spec()];
    for c in mission.controllers() {
        v.push(ControllerNode::new(mission, &c.name, mode).unwrap().spec());
    }
    if Topology::of(mission).has_coordinator() {
        v.push(CoordinatorNode::new(mission, mode).spec());
    }
    let rec = Recorder::create(&dir.join("run.mcap"), mission).unwrap();
    v.push(Logger::new(rec, dir.join("run.mcap")).spec());
    v
}

#[test]
fn every_process_opens_exactly_what_the_registry_says_for_every_shipped_mission() {
    let dir = std::env::temp_dir().join(format!("tandem-topology-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for name in [
        "cooperative",
        "bimanual",
        "cooperative_course",
        "uvms_nodule",
        "ring16",
    ] {
        let mission = Mission::load(config(name), &[]).unwrap();
        let topology = Topology::of(&mission);
        for mode in [Mode::Lockstep, Mode::Realtime] {
            let specs = specs(&mission, mode, &dir);
            let roles: Vec<&Role> = specs.iter().map(|s| &s.role).collect();
            assert_eq!(roles.len(), topology.start_order(true).len(), "{name}");
            for spec in &specs {
                assert_eq!(
                    opened(spec),
                    registry(&topology, &spec.role),
                    "{name} {mode:?}: {} (inputs, outputs)",
                    spec.role
                );
            }
            // Whom the registry wakes waits on a wake service; the logger polls.
            for role in topology.woken() {
                assert!(role == Role::Supervisor || roles.contains(&&role), "{role}");
            }
            assert!(!topology.woken().contains(&Role::Logger));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
