//! The in-memory executor: a run's real processes in one thread, their messages routed
//! as the bus routes them (each topic to the processes that read it, a wake-up for the
//! ones it wakes), in a fixed order. `tandem sim` is this executor on the lockstep nodes,
//! so a lockstep run on the bus and the simulation run the same code.
//!
//! Deterministic: processes run one at a time, oldest wake-up first; the clock stands
//! still while any process has work and moves only when every process waits, to the
//! first timeout, which then wakes its process without an event.

use std::collections::VecDeque;

use tandem_messages::topics::{Owned, TopicId, EVENTS};
use tandem_messages::{EventKind, ProcessEvent, Role};

use crate::memory::MemoryIo;
use crate::misfits::{Misfits, Verdict};
use crate::node::{Io, IoError, Msg, Next, Process, Spec, Woken};
use crate::topology::Topology;

/// A process of the executor that failed.
#[derive(Debug, thiserror::Error)]
#[error("{role}")]
pub struct ExecError {
    /// The process.
    pub role: Role,
    /// What it reported.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

/// A [`Process`] with its error boxed, so that processes of every type share one queue.
trait Driven {
    fn start(&mut self, io: &mut dyn Io) -> Result<Next, ExecError>;
    fn input(&mut self, msg: Msg<'_>, io: &mut dyn Io) -> Result<(), ExecError>;
    fn wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, ExecError>;
    fn stop(&mut self, io: &mut dyn Io) -> Result<(), ExecError>;
    fn ready_text(&self) -> String;
}

struct Boxed<P> {
    process: P,
    role: Role,
}

impl<P: Process> Boxed<P> {
    fn boxed(&self) -> impl FnOnce(P::Error) -> ExecError + '_ {
        |e| ExecError {
            role: self.role.clone(),
            source: Box::new(e),
        }
    }
}

impl<P: Process> Driven for Boxed<P> {
    fn start(&mut self, io: &mut dyn Io) -> Result<Next, ExecError> {
        let r = self.process.start(io);
        r.map_err(self.boxed())
    }

    fn input(&mut self, msg: Msg<'_>, io: &mut dyn Io) -> Result<(), ExecError> {
        let r = self.process.input(msg, io);
        r.map_err(self.boxed())
    }

    fn wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, ExecError> {
        let r = self.process.wake(woken, io);
        r.map_err(self.boxed())
    }

    fn stop(&mut self, io: &mut dyn Io) -> Result<(), ExecError> {
        let r = self.process.stop(io);
        r.map_err(self.boxed())
    }

    fn ready_text(&self) -> String {
        self.process.ready_text()
    }
}

/// Where a process is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Life {
    /// Added, not started.
    Idle,
    /// Waiting: woken by an event, or without one at this time (ns; None: never).
    Waiting(Option<u64>),
    /// Stopped.
    Done,
}

struct Slot<'a> {
    process: Box<dyn Driven + 'a>,
    spec: Spec,
    io: MemoryIo,
    /// Messages delivered to it and not yet taken, oldest first.
    inbox: Vec<Owned>,
    /// The topics whose samples wake it.
    woken_by: Vec<TopicId>,
    life: Life,
    queued: bool,
    misfits: Misfits,
}

/// A run's processes, stepped in one thread (see the module).
pub struct Executor<'a> {
    slots: Vec<Slot<'a>>,
    topology: Topology,
    /// The process whose end ends the run (the plant).
    end: Role,
    queue: VecDeque<usize>,
    clock_ns: u64,
    /// The newest message of each topic: what a process that starts late finds.
    newest: Vec<Option<Owned>>,
    scratch: Vec<Owned>,
    tamper: Option<Tamper<'a>>,
}

/// A hand on the wire: changes each message after it is sent and before anyone sees it
/// (tests: garbage from a process of the run).
pub type Tamper<'a> = Box<dyn FnMut(&mut Owned) + 'a>;

impl<'a> Executor<'a> {
    /// An executor of `topology`'s run that ends when `end` stops.
    pub fn new(topology: Topology, end: Role) -> Self {
        Self {
            slots: Vec::new(),
            topology,
            end,
            queue: VecDeque::new(),
            clock_ns: 0,
            newest: vec![None; TopicId::ALL.len()],
            scratch: Vec::new(),
            tamper: None,
        }
    }

    /// Puts `f` on the wire: every message sent from now on passes through it first.
    pub fn tamper(&mut self, f: impl FnMut(&mut Owned) + 'a) {
        self.tamper = Some(Box::new(f));
    }

    /// Adds `process`; processes start in the order they are added.
    pub fn add(&mut self, process: impl Process + 'a) {
        let spec = process.spec();
        let role = spec.role.clone();
        let woken_by = (TopicId::ALL.iter().copied())
            .filter(|&t| self.topology.wakes(t).contains(&role))
            .collect();
        self.slots.push(Slot {
            process: Box::new(Boxed { process, role }),
            spec,
            io: MemoryIo::at(0),
            inbox: Vec::new(),
            woken_by,
            life: Life::Idle,
            queued: false,
            misfits: Misfits::new(self.topology.sizes()),
        });
    }

    /// The clock (ns): zero unless a process had to wait for a timeout.
    pub fn now_ns(&self) -> u64 {
        self.clock_ns
    }

    /// Runs every process until the end process stops (or no process can go on), then
    /// stops the others, last added first. `observe` sees every message sent, in order.
    pub fn run(&mut self, observe: &mut dyn FnMut(Msg<'_>)) -> Result<(), ExecError> {
        for i in 0..self.slots.len() {
            self.start(i, observe)?;
        }
        while !self.ended() {
            if let Some(i) = self.queue.pop_front() {
                self.slots[i].queued = false;
                self.step(i, true, observe)?;
            } else if let Some((i, at)) = self.first_timeout() {
                self.clock_ns = self.clock_ns.max(at);
                self.step(i, false, observe)?;
            } else {
                break;
            }
        }
        for i in (0..self.slots.len()).rev() {
            if self.slots[i].life != Life::Done {
                self.stop(i, observe)?;
            }
        }
        Ok(())
    }

    fn ended(&self) -> bool {
        self.slots
            .iter()
            .any(|s| s.spec.role == self.end && s.life == Life::Done)
    }

    /// The earliest timeout of a waiting process, first added first on a tie.
    fn first_timeout(&self) -> Option<(usize, u64)> {
        let waits = self.slots.iter().enumerate();
        waits
            .filter_map(|(i, s)| match s.life {
                Life::Waiting(Some(at)) => Some((i, at)),
                _ => None,
            })
            .min_by_key(|&(i, at)| (at, i))
    }

    fn start(&mut self, i: usize, observe: &mut dyn FnMut(Msg<'_>)) -> Result<(), ExecError> {
        let slot = &mut self.slots[i];
        slot.io.now_ns = self.clock_ns;
        let misfits = &slot.misfits;
        slot.io.newest = (slot.spec.inputs.iter())
            .filter_map(|&t| self.newest[t as usize])
            .filter(|m| misfits.fits(m.as_msg(), tandem_bus::wall_ns()))
            .collect();
        let next = slot.process.start(&mut slot.io)?;
        let role = slot.spec.role.to_string();
        let ready = ProcessEvent::new(EventKind::Ready, &role, &slot.process.ready_text());
        slot.io
            .send(EVENTS.msg(&ready))
            .map_err(|e| io_error(&slot.spec, e))?;
        self.then(i, next, observe)
    }

    /// Delivers what came for process `i`, in its inputs' order, then wakes it.
    fn step(
        &mut self,
        i: usize,
        by_event: bool,
        observe: &mut dyn FnMut(Msg<'_>),
    ) -> Result<(), ExecError> {
        let received = self.deliver(i)?;
        let slot = &mut self.slots[i];
        slot.io.now_ns = self.clock_ns;
        let woken = Woken {
            by_event,
            at_ns: self.clock_ns,
            received,
        };
        let next = slot.process.wake(woken, &mut slot.io)?;
        self.then(i, next, observe)
    }

    fn stop(&mut self, i: usize, observe: &mut dyn FnMut(Msg<'_>)) -> Result<(), ExecError> {
        self.deliver(i)?;
        let slot = &mut self.slots[i];
        slot.io.now_ns = self.clock_ns;
        slot.process.stop(&mut slot.io)?;
        slot.life = Life::Done;
        self.route(i, observe);
        Ok(())
    }

    /// Routes what process `i` sent, and waits as `next` says.
    fn then(
        &mut self,
        i: usize,
        next: Next,
        observe: &mut dyn FnMut(Msg<'_>),
    ) -> Result<(), ExecError> {
        self.route(i, observe);
        let now = self.clock_ns;
        self.slots[i].life = match next {
            Next::Wait(d) => Life::Waiting(Some(now.saturating_add(d.as_nanos() as u64))),
            Next::Until(at) => Life::Waiting(Some(at.max(now))),
            Next::Finish => return self.stop(i, observe),
        };
        Ok(())
    }

    fn deliver(&mut self, i: usize) -> Result<usize, ExecError> {
        let slot = &mut self.slots[i];
        std::mem::swap(&mut slot.inbox, &mut self.scratch);
        let mut n = 0;
        for &topic in &slot.spec.inputs {
            if slot.io.closed.contains(&topic) {
                continue;
            }
            for m in self.scratch.iter().filter(|m| m.topic() == topic) {
                match (slot.misfits).judge(&slot.spec.role, m.as_msg(), tandem_bus::wall_ns()) {
                    Verdict::Fits => {}
                    Verdict::Drop => continue,
                    Verdict::Report(fault) => {
                        if !slot.spec.is_observer() {
                            let sent = slot.io.send(EVENTS.msg(&fault));
                            sent.map_err(|e| io_error(&slot.spec, e))?;
                        }
                        continue;
                    }
                }
                slot.process.input(m.as_msg(), &mut slot.io)?;
                n += 1;
            }
        }
        self.scratch.clear();
        Ok(n)
    }

    /// Hands what process `i` sent to every process that reads its topic (the sender
    /// too, as on the bus: the central controller reads the phase it sends), and queues
    /// the ones it wakes.
    fn route(&mut self, from: usize, observe: &mut dyn FnMut(Msg<'_>)) {
        let mut sent = std::mem::take(&mut self.slots[from].io.sent);
        // Only a process yet to start asks for the newest message of a topic.
        let starting = self.slots.iter().any(|s| s.life == Life::Idle);
        for m in &mut sent {
            if let Some(t) = self.tamper.as_mut() {
                t(m);
            }
            let m = &*m;
            let topic = m.topic();
            observe(m.as_msg());
            if starting {
                self.newest[topic as usize] = Some(*m);
            }
            for (i, slot) in self.slots.iter_mut().enumerate() {
                let reads = slot.spec.inputs.contains(&topic) && !slot.io.closed.contains(&topic);
                if slot.life == Life::Done || !reads {
                    continue;
                }
                slot.inbox.push(*m);
                let woken = slot.woken_by.contains(&topic);
                if woken && !slot.queued && slot.life != Life::Idle {
                    slot.queued = true;
                    self.queue.push_back(i);
                }
            }
        }
        sent.clear();
        self.slots[from].io.sent = sent;
    }
}

fn io_error(spec: &Spec, e: IoError) -> ExecError {
    ExecError {
        role: spec.role.clone(),
        source: Box::new(e),
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use tandem_messages::topics::{COMMAND, PLANT_STATE};
    use tandem_messages::{Command, PlantState, PlantTiming};

    use super::*;
    use crate::node::Priority;
    use crate::topology::topology;

    #[derive(Debug, thiserror::Error)]
    #[error("toy failed: {0}")]
    struct ToyError(String);

    impl From<IoError> for ToyError {
        fn from(e: IoError) -> Self {
            Self(e.to_string())
        }
    }

    /// A plant of one robot: state k out; once the command of tick k is in, state k+1;
    /// finishes at `last`. Without a controller it waits for a timeout, then finishes.
    struct Plant {
        tick: u64,
        last: u64,
        commanded: bool,
        woken: Vec<Woken>,
    }

    impl Plant {
        fn new(last: u64) -> Self {
            Self {
                tick: 0,
                last,
                commanded: false,
                woken: Vec::new(),
            }
        }

        fn state(&self) -> PlantState {
            let mut s = PlantState {
                robot_count: 2,
                ..PlantState::default()
            };
            s.header.tick = self.tick;
            s
        }
    }

    impl Process for &mut Plant {
        type Error = ToyError;
        fn spec(&self) -> Spec {
            Spec {
                role: Role::Plant,
                inputs: vec![TopicId::Command],
                outputs: vec![TopicId::State, TopicId::Timing],
                priority: Priority::Normal,
            }
        }
        fn start(&mut self, io: &mut dyn Io) -> Result<Next, ToyError> {
            io.send(PLANT_STATE.msg(&self.state()))?;
            Ok(Next::Wait(Duration::from_millis(50)))
        }
        fn input(&mut self, msg: Msg<'_>, _io: &mut dyn Io) -> Result<(), ToyError> {
            self.commanded |= COMMAND
                .payload(msg)
                .is_some_and(|c| c.header.tick == self.tick);
            Ok(())
        }
        fn wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, ToyError> {
            self.woken.push(woken);
            if !woken.by_event || self.tick == self.last {
                return Ok(Next::Finish);
            }
            if std::mem::take(&mut self.commanded) {
                self.tick += 1;
                io.send(PLANT_STATE.msg(&self.state()))?;
            }
            Ok(Next::Wait(Duration::from_millis(50)))
        }
        fn stop(&mut self, io: &mut dyn Io) -> Result<(), ToyError> {
            io.send(Msg::Timing(&PlantTiming::default()))?;
            Ok(())
        }
    }

    /// A controller that commands each state it gets, and fails at `fail_at`.
    struct Controller {
        fail_at: Option<u64>,
    }

    impl Process for Controller {
        type Error = ToyError;
        fn spec(&self) -> Spec {
            Spec {
                role: Role::controller("central"),
                inputs: vec![TopicId::State],
                outputs: vec![TopicId::Command],
                priority: Priority::Normal,
            }
        }
        fn start(&mut self, _io: &mut dyn Io) -> Result<Next, ToyError> {
            Ok(Next::Wait(Duration::from_millis(20)))
        }
        fn input(&mut self, msg: Msg<'_>, io: &mut dyn Io) -> Result<(), ToyError> {
            let Some(s) = PLANT_STATE.payload(msg) else {
                return Ok(());
            };
            if Some(s.header.tick) == self.fail_at {
                return Err(ToyError(format!("at tick {}", s.header.tick)));
            }
            let mut c = Command::default();
            c.header.tick = s.header.tick;
            io.send(Msg::Command(&c))?;
            Ok(())
        }
        fn wake(&mut self, _woken: Woken, _io: &mut dyn Io) -> Result<Next, ToyError> {
            Ok(Next::Wait(Duration::from_millis(20)))
        }
        fn stop(&mut self, _io: &mut dyn Io) -> Result<(), ToyError> {
            Ok(())
        }
    }

    fn names(m: Msg<'_>) -> String {
        format!("{}{}", m.topic().name(), m.header().tick)
    }

    #[test]
    fn messages_go_where_the_table_says_in_order_and_the_clock_stands_still() {
        let mut plant = Plant::new(2);
        let mut ex = Executor::new(topology(false), Role::Plant);
        ex.add(Controller { fail_at: None });
        ex.add(&mut plant);
        let mut seen = Vec::new();
        ex.run(&mut |m| seen.push(names(m))).unwrap();
        let want = [
            "tandem/events0", // the controller's ready
            "tandem/plant/state0",
            "tandem/events0", // the plant's ready
            "tandem/command0",
            "tandem/plant/state1",
            "tandem/command1",
            "tandem/plant/state2",
            "tandem/command2",
            "tandem/plant/timing0",
        ];
        assert_eq!(seen, want);
        assert_eq!(ex.now_ns(), 0, "no process waited for a timeout");
        drop(ex);
        assert!(plant.woken.iter().all(|w| w.by_event && w.received == 1));
    }

    #[test]
    fn when_every_process_waits_the_clock_moves_to_the_first_timeout() {
        let mut plant = Plant::new(5);
        let mut ex = Executor::new(topology(false), Role::Plant);
        ex.add(&mut plant);
        let mut states = 0;
        ex.run(&mut |m| states += usize::from(m.topic() == TopicId::State))
            .unwrap();
        assert_eq!(ex.now_ns(), 50_000_000);
        drop(ex);
        assert_eq!(states, 1);
        assert_eq!(plant.woken.len(), 1);
        assert!(!plant.woken[0].by_event);
        assert_eq!(plant.woken[0].at_ns, 50_000_000);
    }

    #[test]
    fn a_failing_process_is_named() {
        let mut plant = Plant::new(5);
        let mut ex = Executor::new(topology(false), Role::Plant);
        ex.add(Controller { fail_at: Some(1) });
        ex.add(&mut plant);
        let e = ex.run(&mut |_| {}).unwrap_err();
        assert_eq!(e.role, Role::controller("central"));
        assert_eq!(e.source.to_string(), "toy failed: at tick 1");
    }

    #[test]
    fn a_tampered_message_is_what_the_readers_and_the_observer_get() {
        let mut plant = Plant::new(3);
        let mut ex = Executor::new(topology(false), Role::Plant);
        ex.add(Controller { fail_at: None });
        ex.add(&mut plant);
        // Every command says tick 0: the plant steps once, then waits in vain.
        ex.tamper(|m| {
            if m.topic() == TopicId::Command {
                m.header_mut().tick = 0;
            }
        });
        let mut commands = Vec::new();
        ex.run(&mut |m| {
            if let Some(c) = COMMAND.payload(m) {
                commands.push(c.header.tick);
            }
        })
        .unwrap();
        assert_eq!(commands, [0, 0]);
        assert_eq!(ex.now_ns(), 50_000_000, "the plant timed out on tick 1");
    }

    #[test]
    fn a_message_that_does_not_fit_the_run_is_dropped_and_reported_once() {
        let mut plant = Plant::new(3);
        let mut ex = Executor::new(topology(false), Role::Plant);
        ex.add(Controller { fail_at: None });
        ex.add(&mut plant);
        ex.tamper(|m| {
            if let Owned::Command(c) = m {
                c.robot = 9; // the run has 2
            }
        });
        let mut faults = Vec::new();
        ex.run(&mut |m| {
            if let Some(e) = EVENTS.payload(m).filter(|e| e.is(EventKind::Fault)) {
                faults.push(e.text().to_string());
            }
        })
        .unwrap();
        drop(ex);
        assert_eq!(plant.tick, 0, "no command reached the plant");
        assert_eq!(faults.len(), 1, "{faults:?}");
        assert!(
            faults[0].contains("robot is 9, the run has 2"),
            "{faults:?}"
        );
    }
}
