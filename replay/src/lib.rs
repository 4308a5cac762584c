//! Replay of a recorded run: each process's real node type (the one `tandem launch`
//! runs) is driven through `MemoryIo` with exactly the inputs its recorded outputs name,
//! and what it sends is compared with what it sent, field by field.
//!
//! Pure: a [`Recorded`] run and a mission in, [`ProcessReplay`]s out. The contract (which
//! stamp names which input, how lives and segments are read) is docs/REPLAY.md,
//! "Replay".
#![warn(missing_docs)]

pub mod compare;
mod controller;
mod coordinator;
mod index;
mod life;
mod plant;
pub mod recorded;
mod senders;

use std::path::PathBuf;

use serde::Serialize;
use tandem_messages::Role;
use tandem_missions::Mission;
use tandem_runtime::{Owned, Topology};

pub use compare::Difference;
pub use recorded::{Cut, Damaged, Recorded};
pub use senders::Senders;

use index::Index;

/// A replay that could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Reading the recording failed.
    #[error(transparent)]
    Read(#[from] tandem_recording::ReadError),
    /// A message is not the payload its topic carries.
    #[error("{}: a message does not read back", .path.display())]
    Json {
        /// The run read.
        path: PathBuf,
        /// The parse error.
        #[source]
        source: serde_json::Error,
    },
    /// The files hold no plant state.
    #[error("{}: no plant states: not a tandem recording", .0.display())]
    Empty(PathBuf),
    /// `--process` names no process of the run.
    #[error("no process `{name}` in this run (processes: {known})")]
    UnknownProcess {
        /// The name given.
        name: String,
        /// The run's processes.
        known: String,
    },
    /// A process could not be replayed (its node refused its inputs, or the recording
    /// lacks what they name).
    #[error("{process}")]
    Node {
        /// The process.
        process: String,
        /// What failed.
        #[source]
        source: NodeError,
    },
}

/// Why a node could not be driven through its recorded inputs.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The plant node refused an input or a wake (a port error in memory: a bug).
    #[error(transparent)]
    Plant(#[from] tandem_plant::PlantError),
    /// A controller node could not start or refused an input or a wake.
    #[error(transparent)]
    Controller(#[from] tandem_controller::ControllerError),
    /// The coordinator node refused an input or a wake.
    #[error(transparent)]
    Coordinator(#[from] tandem_coordinator::CoordinatorError),
    /// A controller's status names a tick whose plant state is not recorded.
    #[error("the plant state of tick {0} is not in the recording")]
    MissingState(u64),
    /// The plant node sent no state after the step from this tick.
    #[error("no state after tick {0}")]
    NoStateAfter(u64),
    /// The role is no controller of the mission.
    #[error("no controller {0} in the mission")]
    NoController(Role),
}

/// What replaying one process found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ProcessReport {
    /// `plant`, `controller.left`, `coordinator`.
    pub process: String,
    /// Ticks whose outputs were compared (every life's, added up).
    pub ticks: u64,
    /// Whether every compared output was equal.
    pub identical: bool,
    /// The first difference in time, if any.
    pub first_difference: Option<Difference>,
    /// The process's lives (epochs) replayed: one plus its restarts.
    pub lives: usize,
    /// The last tick compared (None: nothing was).
    pub last_tick: Option<u64>,
    /// Where the recording is cut (replay stops before it), if it is.
    pub cut: Option<Cut>,
}

/// One process replayed: the report, and what it sent (for `--record`), each with its
/// recording topic.
#[derive(Clone, Debug)]
pub struct ProcessReplay {
    /// The comparison.
    pub report: ProcessReport,
    /// The replayed outputs, oldest first, measured fields carried from the recording
    /// (empty unless [`Outputs::Kept`]).
    pub outputs: Vec<(String, Owned)>,
}

/// What a replay does with the outputs it replays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outputs {
    /// Compares each as it is sent, then drops it: memory does not grow with them.
    Compared,
    /// Compares and keeps them all (`tandem replay --record`).
    Kept,
}

/// The processes of `mission` a replay can run, in start order: the plant, each
/// controller, the coordinator.
pub fn processes(mission: &Mission) -> Vec<Role> {
    let topo = Topology::of(mission);
    let mut v = vec![Role::Plant];
    v.extend(topo.controller_roles());
    if topo.has_coordinator() {
        v.push(Role::Coordinator);
    }
    v
}

/// `names` as roles of `mission`'s run (all of them when empty).
pub fn select(mission: &Mission, names: &[String]) -> Result<Vec<Role>, ReplayError> {
    let all = processes(mission);
    if names.is_empty() {
        return Ok(all);
    }
    names
        .iter()
        .map(|n| {
            all.iter()
                .find(|r| r.to_string() == *n)
                .cloned()
                .ok_or_else(|| ReplayError::UnknownProcess {
                    name: n.clone(),
                    known: all
                        .iter()
                        .map(ToString::to_string)
                        .collect::<Vec<_>>()
                        .join(", "),
                })
        })
        .collect()
}

/// Replays `which` processes of `rec` with `mission` (the recorded one, or with overrides
/// for a what-if): each life of each, on the inputs it consumed, up to the recording's cut.
pub fn replay(
    rec: &Recorded,
    mission: &Mission,
    which: &[Role],
    outputs: Outputs,
) -> Result<Vec<ProcessReplay>, ReplayError> {
    let cut = rec.cut(mission);
    let mut ix = Index::new(rec, mission, cut.as_ref().map_or(u64::MAX, |c| c.tick));
    ix.keep = outputs == Outputs::Kept;
    let ix = ix;
    let one = |role: &Role| -> Result<ProcessReplay, ReplayError> {
        let lives = match role {
            Role::Plant => plant::replay(&ix, mission),
            Role::Coordinator => coordinator::replay(&ix, mission),
            Role::Controller(_) => controller::replay(&ix, mission, role),
            _ => Ok(Vec::new()),
        }
        .map_err(|source| ReplayError::Node {
            process: role.to_string(),
            source,
        })?;
        Ok(life::report(role, lives, cut.clone()))
    };
    // The processes are independent given the recording: one thread each.
    std::thread::scope(|s| {
        let handles: Vec<_> = which.iter().map(|r| s.spawn(|| one(r))).collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    })
}

/// The process that sent `m` in `mission`'s run (None: not a payload replay compares):
/// its topic's one publisher, or the controller of its robot or its controller index.
pub fn sender(mission: &Mission, m: &Owned) -> Option<Role> {
    Senders::of(mission).of_msg(m.as_msg()).cloned()
}

impl Recorded {
    /// Every recorded payload, in recording order by topic.
    pub fn outputs(&self) -> impl Iterator<Item = Owned> + '_ {
        self.messages().map(|m| Owned::of(m.msg))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::{Command, ControllerStatus, MissionPhase, PlantState, ProcessEvent};

    #[test]
    fn the_sender_is_the_topics_publisher_or_the_controller_of_its_robot() {
        let m = tandem_testkit::mission("cooperative");
        let sender = |o: Owned| sender(&m, &o).map(|r| r.to_string());
        assert_eq!(
            sender(Owned::State(PlantState::default())).as_deref(),
            Some("plant")
        );
        assert_eq!(
            sender(Owned::Phase(MissionPhase::default())).as_deref(),
            Some("coordinator")
        );
        let right = Command {
            robot: 1,
            ..Command::default()
        };
        assert_eq!(
            sender(Owned::Command(right)).as_deref(),
            Some("controller.right")
        );
        let status = ControllerStatus::default();
        assert_eq!(
            sender(Owned::Status(status)).as_deref(),
            Some("controller.left")
        );
        // Not compared: no sender.
        let event = ProcessEvent::new(tandem_messages::EventKind::Ready, "plant", "");
        assert_eq!(sender(Owned::Event(event)), None);
        assert_eq!(sender(Owned::Restore(PlantState::default())), None);
    }
}
