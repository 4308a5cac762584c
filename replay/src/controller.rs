//! A controller's lives replayed: each tick it computed (a status names it: the state's
//! tick and the phase's), fed the state and phase it ran on, the coordinator's answer its
//! command names (or the wait's end its hold says), and each zero command it sent when
//! the plant went silent.

use std::collections::BTreeMap;

use tandem_controller::ControllerNode;
use tandem_messages::{Command, ControllerStatus, Role};
use tandem_missions::Mission;
use tandem_runtime::{MemoryIo, Mode, Msg, Owned, Process, Topology, Woken};

use crate::life::Life;
use crate::window::Tick;
use crate::{Feed, NodeError};

/// The zero-command batches a life sent after computing a tick: its batches of that tick
/// (one command per robot each) after the first. Pure.
fn zeros_after(commands: usize, robots: usize) -> usize {
    (commands / robots.max(1)).saturating_sub(1)
}

/// Drives one node; `t` is its clock (ns), the runtime's in a real run.
struct Driver {
    node: ControllerNode,
    io: MemoryIo,
    t: u64,
    last_fresh: u64,
    /// The life's recorded outputs, and what it sent compared with them (taken out of the
    /// ports after each event).
    life: Life,
}

/// What every life of one controller shares.
struct Spec {
    mission: Mission,
    name: String,
    index: u32,
    robots: Vec<u32>,
    owns_phase: bool,
    mode: Mode,
    coop_wait_ns: u64,
    stale_ns: u64,
}

impl Spec {
    /// This controller's messages in `tick`: its statuses, its robots' commands and
    /// requests, and its phases if it owns the phase.
    fn mine<'t>(&self, tick: &'t Tick) -> Vec<Msg<'t>> {
        let mut v: Vec<Msg<'t>> = tick
            .statuses()
            .filter(|s| s.controller == self.index)
            .map(Msg::Status)
            .collect();
        v.extend(
            tick.commands()
                .filter(|c| self.robots.contains(&c.robot))
                .map(Msg::Command),
        );
        v.extend(
            tick.requests()
                .filter(|r| self.robots.contains(&r.robot))
                .map(Msg::Request),
        );
        if self.owns_phase {
            v.extend(tick.phases().map(Msg::Phase));
        }
        v.sort_by_key(|m| m.header().seq);
        v
    }
}

impl Driver {
    /// Compares what the node sent (before the cut, payloads only).
    fn drain(&mut self, f: &Feed<'_>) {
        for m in &self.io.sent {
            if crate::compare::tick_of(m) < f.cut {
                if let Some(t) = f.names.topic_of(&m.as_msg()) {
                    self.life.push(t, m.as_msg());
                }
            }
        }
        self.io.sent.clear();
    }

    fn wake(&mut self, by_event: bool) -> Result<(), NodeError> {
        self.io.now_ns = self.t;
        let woken = Woken {
            by_event,
            at_ns: self.t,
            received: usize::from(by_event),
        };
        self.node.wake(woken, &mut self.io)?;
        self.t += 1_000;
        Ok(())
    }

    fn input(&mut self, msg: Msg<'_>) -> Result<(), NodeError> {
        Ok(self.node.input(msg, &mut self.io)?)
    }

    /// Tick `k`: its state and phase, the wake; then, if it asked the coordinator, the
    /// answer its command names (a hold: the wait ends without one).
    fn compute(
        &mut self,
        f: &Feed<'_>,
        spec: &Spec,
        k: u64,
        phase_tick: u64,
        first: Option<&Command>,
    ) -> Result<(), NodeError> {
        let w = f.w;
        let Some(state) = w.state(k) else {
            return Err(NodeError::MissingState(k));
        };
        self.input(Msg::State(state))?;
        let p = if spec.mode == Mode::Lockstep {
            k
        } else {
            phase_tick
        };
        if let Some(phase) = w.phase(p) {
            self.input(Msg::Phase(phase))?;
        }
        self.drain(f);
        self.last_fresh = self.t;
        self.wake(true)?;
        let sent = |f: &dyn Fn(&Owned) -> bool| self.io.sent.iter().any(f);
        let asked = sent(&|m| matches!(m, Owned::Request(r) if r.header.tick == k));
        let answered = sent(&|m| matches!(m, Owned::Command(c) if c.header.tick == k));
        if !asked || answered {
            return Ok(());
        }
        let Some(c) = first else {
            return Ok(()); // the life ended waiting
        };
        let answer = w
            .velocities(k)
            .find(|a| a.header.stamp_ns == c.answer_ns)
            .or_else(|| w.velocities(k).last());
        match answer {
            Some(a) if c.hold == 0 => {
                self.input(Msg::Velocity(a))?;
                self.wake(true)
            }
            _ => {
                self.t += spec.coop_wait_ns + 1;
                self.wake(false)
            }
        }
    }

    /// The plant went silent: the stale limit passes without a state.
    fn zero(&mut self, spec: &Spec) -> Result<(), NodeError> {
        self.t = self.t.max(self.last_fresh + spec.stale_ns + 1);
        self.wake(false)
    }
}

/// One controller's lives, fed tick by tick.
pub struct Controller {
    spec: Spec,
    /// The tick of each phase owner's life's first phase (the survey's).
    starts: BTreeMap<u64, u64>,
    lives: BTreeMap<u64, Driver>,
}

impl Controller {
    /// Controller `role` of `mission`'s run (in `mode`), before any tick; `starts`: the
    /// tick of each phase owner's life's first phase.
    pub fn new(
        mission: &Mission,
        role: &Role,
        mode: Mode,
        starts: BTreeMap<u64, u64>,
    ) -> Result<Self, NodeError> {
        let spec = mission
            .controllers()
            .into_iter()
            .find(|c| Role::controller(c.name.clone()) == *role)
            .ok_or_else(|| NodeError::NoController(role.clone()))?;
        let period = 1e9 / mission.rate_hz;
        Ok(Self {
            spec: Spec {
                mission: mission.clone(),
                index: spec.index as u32,
                robots: spec.robots.iter().map(|&r| r as u32).collect(),
                owns_phase: Topology::of(mission).phase_owner() == *role,
                name: spec.name,
                mode,
                coop_wait_ns: (period * mission.faults.coop_wait_ticks as f64) as u64,
                stale_ns: (period * mission.faults.stale_ticks as f64) as u64,
            },
            starts,
            lives: BTreeMap::new(),
        })
    }

    /// Tick `k`'s recorded outputs, each into its life, a life started at its first
    /// message. Compared: the outputs of the ticks it computed (a tick without its status,
    /// the life's last when it died between its commands and its status, names no
    /// phase), and its phases.
    pub fn record(&mut self, f: &Feed<'_>, k: u64) -> Result<(), NodeError> {
        let Some(tick) = f.w.tick(k) else {
            return Ok(());
        };
        let mine = self.spec.mine(tick);
        for m in &mine {
            let epoch = m.header().epoch;
            if !self.lives.contains_key(&epoch) {
                let d = self.start(f, epoch)?;
                self.lives.insert(epoch, d);
            }
        }
        if k >= f.cut {
            return Ok(());
        }
        for (&epoch, d) in &mut self.lives {
            let of_life = || mine.iter().filter(move |m| m.header().epoch == epoch);
            let computed = of_life().any(|m| matches!(m, Msg::Status(_)));
            for m in of_life().filter(|m| computed || matches!(m, Msg::Phase(_))) {
                if let Some(t) = f.names.topic_of(m) {
                    d.life.record(&t, *m);
                }
            }
        }
        Ok(())
    }

    /// A life started at its first message: a restarted phase owner resumes from the
    /// state its first phase names.
    fn start(&self, f: &Feed<'_>, epoch: u64) -> Result<Driver, NodeError> {
        let mut io = MemoryIo::at(1_000_000);
        io.epoch = epoch;
        if let Some(t) = self
            .starts
            .get(&epoch)
            .copied()
            .filter(|_| self.spec.owns_phase)
        {
            if let Some(s) = f.w.state(t).filter(|_| t > 0) {
                io.offer(tandem_bus::PLANT_STATE, *s);
            }
        }
        let node = ControllerNode::new(&self.spec.mission, &self.spec.name, self.spec.mode)?;
        let mut d = Driver {
            node,
            io,
            t: 1_000_000,
            last_fresh: 1_000_000,
            life: Life::new(f.keep),
        };
        d.node.start(&mut d.io)?;
        d.t += 1_000;
        Ok(d)
    }

    /// Replays tick `k` (before the cut) in every life: each status of it a computation,
    /// each later batch of its commands a zero command.
    pub fn replay(&mut self, f: &Feed<'_>, k: u64) -> Result<(), NodeError> {
        let Some(tick) = f.w.tick(k).filter(|_| k < f.cut) else {
            return Ok(());
        };
        let spec = &self.spec;
        for (&epoch, d) in &mut self.lives {
            let mut statuses: Vec<&ControllerStatus> = tick
                .statuses()
                .filter(|s| s.controller == spec.index && s.header.epoch == epoch)
                .collect();
            if statuses.is_empty() {
                continue;
            }
            statuses.sort_by_key(|s| s.header.seq);
            let commands = || {
                tick.commands()
                    .filter(|c| c.header.epoch == epoch && spec.robots.contains(&c.robot))
            };
            let first = commands().min_by_key(|c| c.header.seq);
            let zeros = zeros_after(commands().count(), spec.robots.len());
            for s in statuses {
                d.compute(f, spec, k, s.phase_tick, first)?;
                for _ in 0..zeros {
                    d.zero(spec)?;
                }
            }
        }
        Ok(())
    }

    /// Takes the kept outputs of every life before tick `before`.
    pub fn take(&mut self, before: u64, out: &mut Vec<crate::recorded::Parsed>) {
        for l in self.lives.values_mut() {
            l.life.take(before, out);
        }
    }

    /// Every life, oldest first, its last outputs compared.
    pub fn finish(self, f: &Feed<'_>) -> Vec<Life> {
        self.lives
            .into_values()
            .map(|mut d| {
                d.drain(f);
                d.life
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_repeated_tick_is_a_zero_batch_after_that_tick() {
        assert_eq!(zeros_after(1, 1), 0);
        assert_eq!(zeros_after(2, 1), 1);
        // Two robots: one batch is both of them.
        assert_eq!(zeros_after(4, 2), 1);
        assert_eq!(zeros_after(2, 2), 0);
        // A life that died inside its first batch sent no zero one.
        assert_eq!(zeros_after(1, 2), 0);
    }
}
