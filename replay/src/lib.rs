//! Replay of a recorded run: each process's real node type (the one `tandem launch`
//! runs) is driven through `MemoryIo` with exactly the inputs its recorded outputs name,
//! and what it sends is compared with what it sent, field by field.
//!
//! Two passes over the recording, in memory that does not grow with it: [`survey`] reads
//! the headers (repeats, cut, mode, how far out of order messages come and how far back
//! inputs reach), then [`replay`] reads the messages again into a window of ticks and
//! feeds every process's lives tick by tick. The contract (which stamp names which input,
//! how lives and segments are read) is docs/REPLAY.md, "Replay".
#![warn(missing_docs)]

pub mod compare;
mod controller;
mod coordinator;
mod life;
mod plant;
pub mod recorded;
mod senders;
pub mod survey;
mod window;

use std::path::{Path, PathBuf};

use serde::Serialize;
use tandem_messages::topics::Msg;
use tandem_messages::Role;
use tandem_missions::Mission;
use tandem_recording::encoding::DecodeError;
use tandem_recording::read::for_each_message;
use tandem_runtime::{Owned, Topology};

pub use compare::Difference;
pub use recorded::{Cut, Damaged, Parsed};
pub use senders::Senders;
pub use survey::{survey, Survey};

use recorded::topic_of;
use window::Window;

/// A replay that could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Reading the recording failed.
    #[error(transparent)]
    Read(#[from] tandem_recording::ReadError),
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
    /// `--record`'s writer failed.
    #[error("writing the replayed outputs")]
    Write(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// A thread to replay a process on could not be started.
    #[error("starting a replay thread")]
    Thread(#[source] std::io::Error),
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

/// What a replay does with the outputs it replays.
pub enum Outputs<'w> {
    /// Compares each as it is sent, then drops it: memory does not grow with them.
    Compared,
    /// Compares them, and gives each, with the recorded messages of the processes not
    /// replayed, to the writer in tick order, a batch at a time once their ticks are
    /// replayed (`tandem replay --record`): memory does not grow with them either.
    Written(&'w mut dyn FnMut(Msg<'_>) -> Written),
}

/// What writing one message gave (`--record`); an error ends the replay.
pub type Written = Result<(), Box<dyn std::error::Error + Send + Sync>>;

/// Each compared output's recording channel.
pub(crate) struct Names(tandem_recording::topics::Names);

impl Names {
    fn of(mission: &Mission) -> Self {
        Self(tandem_recording::topics::Names::of(mission))
    }

    /// The recording topic of an output (None: not a compared payload).
    pub(crate) fn topic_of(&self, m: &Msg<'_>) -> Option<String> {
        if !senders::replays(m.topic()) {
            return None;
        }
        self.0.channel(*m).map(str::to_string)
    }
}

/// How much of the recording the second pass held.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Held {
    /// Ticks it waited past a tick before taking it as complete (the survey's disorder,
    /// plus one).
    pub ahead: u64,
    /// Ticks it kept a replayed tick for the inputs that name older ones.
    pub back: u64,
    /// The most ticks held at once.
    pub most_ticks: usize,
}

/// What a replay did: each process's report, and what it held.
#[derive(Debug, Default)]
pub struct Replayed {
    /// One per process replayed, in the order asked.
    pub processes: Vec<ProcessReport>,
    /// The window held.
    pub held: Held,
}

/// What every driver is fed with at each step: the window, the first tick not compared,
/// the channel names of the outputs, and whether outputs are kept (`--record`).
pub(crate) struct Feed<'a> {
    pub w: &'a Window,
    pub cut: u64,
    pub names: &'a Names,
    pub keep: bool,
}

/// One process's driver.
enum Driver {
    Plant(plant::Plant),
    Controller(controller::Controller),
    Coordinator(coordinator::Coordinator),
}

/// The drivers and where the second pass is: the last tick released into the lives (its
/// messages all read) and the last replayed.
struct Pass<'m> {
    drivers: Vec<(Role, Driver)>,
    which: &'m [Role],
    senders: Senders,
    names: Names,
    cut: u64,
    held: Held,
    released: Option<u64>,
    replayed: Option<u64>,
    /// `--record`'s writer, and the recorded messages of the processes not replayed
    /// that are released and not yet written.
    writer: Option<&'m mut dyn FnMut(Msg<'_>) -> Written>,
    others: Vec<Parsed>,
}

/// One step of the second pass, the same for every process.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Step {
    /// Tick `r` is read whole: its recorded outputs into the lives.
    Release(u64),
    /// Tick `k` is replayed (its next tick is released).
    Replay(u64),
}

/// Ticks released at once: the processes run on a thread each over a batch.
const BATCH: u64 = 256;

/// The stack of a process's thread: a node's buffers are sized for 16 robots.
const NODE_STACK: usize = 64 << 20;

impl Driver {
    /// Takes the kept outputs of every life before tick `before`.
    fn take(&mut self, before: u64, out: &mut Vec<Parsed>) {
        match self {
            Driver::Plant(p) => p.take(before, out),
            Driver::Controller(c) => c.take(before, out),
            Driver::Coordinator(c) => c.take(before, out),
        }
    }

    /// Runs `steps` on this process's lives.
    fn run(&mut self, f: &Feed<'_>, steps: &[Step]) -> Result<(), NodeError> {
        for step in steps {
            match (step, &mut *self) {
                (Step::Release(r), Driver::Plant(p)) => p.record(f, *r),
                (Step::Release(r), Driver::Controller(c)) => c.record(f, *r)?,
                (Step::Release(r), Driver::Coordinator(c)) => c.record(f, *r)?,
                (Step::Replay(k), Driver::Plant(p)) => p.replay(f, *k)?,
                (Step::Replay(k), Driver::Controller(c)) => c.replay(f, *k)?,
                (Step::Replay(k), Driver::Coordinator(c)) => c.replay(f, *k)?,
            }
        }
        Ok(())
    }
}

impl Pass<'_> {
    /// Writes the others' messages before tick `before` and `outputs`, in tick order
    /// (others first within a tick, as the recording had them).
    fn write(&mut self, before: u64, outputs: Vec<Parsed>) -> Result<(), ReplayError> {
        let Some(writer) = &mut self.writer else {
            return Ok(());
        };
        let split = self.others.partition_point(|m| m.header().tick < before);
        let mut due: Vec<Parsed> = self.others.drain(..split).chain(outputs).collect();
        due.sort_by_key(|m| m.header().tick);
        for m in &due {
            writer(m.msg()).map_err(ReplayError::Write)?;
        }
        Ok(())
    }

    fn node(role: &Role, source: NodeError) -> ReplayError {
        ReplayError::Node {
            process: role.to_string(),
            source,
        }
    }

    /// The steps that release the ticks held whose messages are all read (`newest`: the
    /// newest tick read; None: the recording is read to its end), each tick replayed
    /// once the next is released.
    fn steps(&mut self, w: &Window, newest: Option<u64>) -> Vec<Step> {
        let ahead = self.held.ahead;
        let done = |k: u64, replayed: Option<u64>| replayed.is_some_and(|x| x >= k);
        let mut steps = Vec::new();
        for r in w.after(self.released) {
            if newest.is_some_and(|n| r.saturating_add(ahead) > n) {
                break;
            }
            steps.push(Step::Release(r));
            // The tick released before (when it is not r - 1), then r - 1.
            if let Some(p) = self
                .released
                .filter(|&p| p.saturating_add(1) < r && !done(p, self.replayed))
            {
                steps.push(Step::Replay(p));
                self.replayed = Some(p);
            }
            if r > 0 && !done(r - 1, self.replayed) {
                steps.push(Step::Replay(r - 1));
                self.replayed = Some(r - 1);
            }
            self.released = Some(r);
        }
        if newest.is_none() {
            if let Some(r) = self.released.filter(|&r| !done(r, self.replayed)) {
                steps.push(Step::Replay(r));
                self.replayed = Some(r);
            }
        }
        steps
    }

    /// Runs the steps due on every process (a thread each), then forgets the ticks no
    /// input can name any more.
    fn advance(&mut self, w: &mut Window, newest: Option<u64>) -> Result<(), ReplayError> {
        let steps = self.steps(w, newest);
        if steps.is_empty() {
            return Ok(());
        }
        let keep = self.writer.is_some();
        let feed = Feed {
            w,
            cut: self.cut,
            names: &self.names,
            keep,
        };
        let feed = &feed;
        std::thread::scope(|s| {
            let runs: Vec<_> = self
                .drivers
                .iter_mut()
                .map(|(role, d)| {
                    let steps = &steps;
                    // The nodes keep their fixed-size buffers on the stack.
                    std::thread::Builder::new()
                        .stack_size(NODE_STACK)
                        .spawn_scoped(s, move || {
                            d.run(feed, steps).map_err(|e| Self::node(role, e))
                        })
                })
                .collect();
            runs.into_iter()
                .map(|h| match h {
                    Ok(h) => h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
                    Err(e) => Err(ReplayError::Thread(e)),
                })
                .collect::<Result<Vec<()>, ReplayError>>()
        })?;
        if keep {
            for step in &steps {
                if let Step::Release(r) = step {
                    let others = w.tick(*r).into_iter().flat_map(|t| t.messages());
                    let theirs = |m: &&Parsed| {
                        self.senders
                            .of_msg(m.msg())
                            .is_none_or(|s| !self.which.contains(s))
                    };
                    self.others.extend(others.filter(theirs).cloned());
                }
            }
            let before = self.replayed.map_or(0, |k| k.saturating_add(1));
            let mut outputs = Vec::new();
            for (_, d) in &mut self.drivers {
                d.take(before, &mut outputs);
            }
            self.write(before, outputs)?;
        }
        if let Some(k) = self.replayed {
            w.forget_before(k.saturating_sub(self.held.back));
        }
        self.held.most_ticks = w.most;
        Ok(())
    }
}

/// Reads every replayed message of `path` in file order into `tx`.
fn read(path: &Path, tx: std::sync::mpsc::SyncSender<(usize, Parsed)>) -> Result<(), ReplayError> {
    let mut channels: Vec<String> = Vec::new();
    for_each_message(path, |_, channel, _, data| {
        let Some(topic) = topic_of(channel) else {
            return Ok(());
        };
        let c = match channels.iter().position(|x| x == channel) {
            Some(c) => c,
            None => {
                channels.push(channel.to_string());
                channels.len() - 1
            }
        };
        let Some(m) = Parsed::of(topic, data)? else {
            return Ok(());
        };
        tx.send((c, m))
            .map_err(|_| DecodeError::Stopped("the replay stopped".into()))
    })?;
    Ok(())
}

/// Replays `which` processes of the run at `path` (as `survey` found it) with
/// `mission` (the recorded one, or with overrides for a what-if): each life of each, on
/// the inputs it consumed, up to the recording's cut.
pub fn replay(
    path: &Path,
    survey: &Survey,
    mission: &Mission,
    which: &[Role],
    outputs: Outputs,
) -> Result<Replayed, ReplayError> {
    let mode = survey.mode;
    let drivers = which
        .iter()
        .filter_map(|role| {
            let d = match role {
                Role::Plant => Ok(Driver::Plant(plant::Plant::new(mission))),
                Role::Coordinator => Ok(Driver::Coordinator(coordinator::Coordinator::new(
                    mission,
                    mode,
                    survey.phase_starts.clone(),
                ))),
                Role::Controller(_) => {
                    controller::Controller::new(mission, role, mode, survey.phase_starts.clone())
                        .map(Driver::Controller)
                }
                _ => return None,
            };
            Some(
                d.map(|d| (role.clone(), d))
                    .map_err(|e| Pass::node(role, e)),
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut pass = Pass {
        drivers,
        which,
        senders: Senders::of(mission),
        names: Names::of(mission),
        cut: survey.cut.as_ref().map_or(u64::MAX, |c| c.tick),
        held: Held {
            ahead: survey.disorder.saturating_add(1),
            back: survey.reach.saturating_add(2),
            most_ticks: 0,
        },
        released: None,
        replayed: None,
        writer: match outputs {
            Outputs::Compared => None,
            Outputs::Written(w) => Some(w),
        },
        others: Vec::new(),
    };
    let mut w = Window::default();
    // Room for a few hundred ticks, so that reading goes on while the processes run.
    let (tx, rx) = std::sync::mpsc::sync_channel::<(usize, Parsed)>(4096);
    std::thread::scope(|s| {
        let reader = s.spawn(|| read(path, tx));
        let driven = drive(&mut pass, &mut w, rx);
        let read = reader
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p));
        driven.and(read)
    })?;
    let feed = Feed {
        w: &w,
        cut: pass.cut,
        names: &pass.names,
        keep: pass.writer.is_some(),
    };
    let mut lives: Vec<(Role, Vec<life::Life>)> = std::mem::take(&mut pass.drivers)
        .into_iter()
        .map(|(role, d)| {
            let lives = match d {
                Driver::Plant(p) => p.finish(),
                Driver::Controller(c) => c.finish(&feed),
                Driver::Coordinator(c) => c.finish(),
            };
            (role, lives)
        })
        .collect();
    let mut outputs = Vec::new();
    for l in lives.iter_mut().flat_map(|(_, lives)| lives.iter_mut()) {
        l.take(u64::MAX, &mut outputs);
    }
    pass.write(u64::MAX, outputs)?;
    let processes = lives
        .into_iter()
        .map(|(role, lives)| life::report(&role, lives, survey.cut.clone()))
        .collect();
    Ok(Replayed {
        processes,
        held: pass.held,
    })
}

/// The second pass's replaying side: each message into the window, the window advanced
/// a batch at a time.
fn drive(
    pass: &mut Pass<'_>,
    w: &mut Window,
    rx: std::sync::mpsc::Receiver<(usize, Parsed)>,
) -> Result<(), ReplayError> {
    let mut newest: Option<u64> = None;
    for (c, m) in rx {
        let tick = m.header().tick;
        // A message of a tick released already repeats one (the survey's disorder says
        // every other comes in time).
        if pass.released.is_some_and(|r| tick <= r) || !w.insert(c, m) {
            continue;
        }
        newest = newest.max(Some(tick));
        let due = newest.map_or(0, |n| n.saturating_sub(pass.held.ahead));
        if pass.released.is_none_or(|r| due >= r + BATCH) {
            pass.advance(w, newest)?;
        }
    }
    pass.advance(w, None)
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

/// The process that sent `m` in `mission`'s run (None: not a payload replay compares):
/// its topic's one publisher, or the controller of its robot or its controller index.
pub fn sender(mission: &Mission, m: &Owned) -> Option<Role> {
    Senders::of(mission).of_msg(m.as_msg()).cloned()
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
