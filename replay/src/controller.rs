//! A controller's lives replayed: each tick it computed (a status names it: the state's
//! tick and the phase's), fed the state and phase it ran on, the coordinator's answer its
//! command names (or the wait's end its hold says), and each zero command it sent when
//! the plant went silent.

use std::collections::{BTreeSet, HashMap};

use tandem_controller::ControllerNode;
use tandem_messages::{Command, ControllerStatus, Role};
use tandem_missions::Mission;
use tandem_runtime::{MemoryIo, Mode, Msg, Owned, Process, Topology, Woken};

use crate::compare::header_of;
use crate::index::{lives, Index};
use crate::life::Life;
use crate::NodeError;

/// One step of a controller's life.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Event {
    /// It computed tick `k` in the phase stamped `phase_tick`.
    Compute { k: u64, phase_tick: u64 },
    /// The plant was silent: it sent zero commands of its last tick.
    Zero,
}

/// The events of one life: its statuses in order, each followed by the zero-command
/// batches sent before the next (a batch repeating a tick already commanded). Pure.
fn events(statuses: &[&ControllerStatus], commands: &[&Command], robots: usize) -> Vec<Event> {
    let mut seen = BTreeSet::new();
    let mut zeros_after: HashMap<u64, usize> = HashMap::new();
    for batch in commands.chunk_by(|a, b| a.header.tick == b.header.tick) {
        let k = batch[0].header.tick;
        let first = seen.insert(k);
        let extra = batch.len() / robots.max(1) - usize::from(first);
        *zeros_after.entry(k).or_default() += extra;
    }
    let mut out = Vec::new();
    for s in statuses {
        let k = s.header.tick;
        out.push(Event::Compute {
            k,
            phase_tick: s.phase_tick,
        });
        let n = zeros_after.get(&k).copied().unwrap_or(0);
        out.extend(std::iter::repeat_n(Event::Zero, n));
    }
    out
}

/// Drives one node; `t` is its clock (ns), the runtime's in a real run.
struct Driver<'i, 'a> {
    ix: &'i Index<'a>,
    node: ControllerNode,
    io: MemoryIo,
    t: u64,
    coop_wait_ns: u64,
    stale_ns: u64,
    last_fresh: u64,
    /// The life's recorded outputs, and what it sent compared with them (taken out of the
    /// ports after each event).
    life: Life<'a>,
}

impl<'a> Driver<'_, 'a> {
    /// Compares what the node sent (before the cut, payloads only).
    fn drain(&mut self) {
        let (ix, cut) = (self.ix, self.ix.cut);
        for m in self.io.sent.drain(..) {
            if crate::compare::tick_of(&m) < cut {
                if let Some(t) = ix.topic_of(&m.as_msg()) {
                    self.life.push(t, m);
                }
            }
        }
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
        k: u64,
        phase_tick: u64,
        first: Option<&Command>,
    ) -> Result<(), NodeError> {
        let ix = self.ix;
        let Some(state) = ix.state(k) else {
            return Err(NodeError::MissingState(k));
        };
        self.input(Msg::State(state))?;
        let p = if ix.mode == Mode::Lockstep {
            k
        } else {
            phase_tick
        };
        if let Some(phase) = ix.phase(p) {
            self.input(Msg::Phase(phase))?;
        }
        self.drain();
        self.last_fresh = self.t;
        self.wake(true)?;
        let asked = self
            .io
            .sent
            .iter()
            .any(|m| matches!(m, Owned::Request(r) if r.header.tick == k));
        let answered = self
            .io
            .sent
            .iter()
            .any(|m| matches!(m, Owned::Command(c) if c.header.tick == k));
        if !asked || answered {
            return Ok(());
        }
        let Some(c) = first else {
            return Ok(()); // the life ended waiting
        };
        let answer = ix.velocities.get(&k).and_then(|v| {
            v.iter()
                .find(|a| a.header.stamp_ns == c.answer_ns)
                .or_else(|| v.last())
        });
        match answer {
            Some(a) if c.hold == 0 => {
                self.input(Msg::Velocity(a))?;
                self.wake(true)
            }
            _ => {
                self.t += self.coop_wait_ns + 1;
                self.wake(false)
            }
        }
    }

    /// The plant went silent: the stale limit passes without a state.
    fn zero(&mut self) -> Result<(), NodeError> {
        self.t = self.t.max(self.last_fresh + self.stale_ns + 1);
        self.wake(false)
    }
}

/// Every life of controller `role`.
pub fn replay<'a>(
    ix: &Index<'a>,
    mission: &Mission,
    role: &Role,
) -> Result<Vec<Life<'a>>, NodeError> {
    let spec = mission
        .controllers()
        .into_iter()
        .find(|c| Role::controller(c.name.clone()) == *role)
        .ok_or_else(|| NodeError::NoController(role.clone()))?;
    let index = spec.index as u32;
    let robots: Vec<u32> = spec.robots.iter().map(|&r| r as u32).collect();
    let owns_phase = Topology::of(mission).phase_owner() == *role;
    let rec = ix.recorded();
    let statuses = lives(
        rec.statuses
            .iter()
            .map(|s| &s.msg)
            .filter(|s| s.controller == index),
    );
    let commands = lives(
        rec.commands
            .iter()
            .map(|c| &c.msg)
            .filter(|c| robots.contains(&c.robot)),
    );
    let requests = lives(
        rec.requests
            .iter()
            .map(|r| &r.msg)
            .filter(|r| robots.contains(&r.robot)),
    );
    let phases = if owns_phase {
        lives(rec.phases.iter().map(|p| &p.msg))
    } else {
        Default::default()
    };
    let epochs: BTreeSet<u64> = statuses
        .keys()
        .chain(commands.keys())
        .chain(requests.keys())
        .chain(phases.keys())
        .copied()
        .collect();
    let mut out = Vec::new();
    for e in epochs {
        let life = Outputs {
            statuses: statuses.get(&e).cloned().unwrap_or_default(),
            commands: commands.get(&e).cloned().unwrap_or_default(),
            requests: requests.get(&e).cloned().unwrap_or_default(),
            phases: phases.get(&e).cloned().unwrap_or_default(),
        };
        out.push(replay_life(
            ix,
            mission,
            &spec.name,
            e,
            &life,
            robots.len(),
        )?);
    }
    Ok(out)
}

/// One life's recorded outputs.
struct Outputs<'a> {
    statuses: Vec<&'a ControllerStatus>,
    commands: Vec<&'a Command>,
    requests: Vec<&'a tandem_messages::CoopRequest>,
    phases: Vec<&'a tandem_messages::MissionPhase>,
}

fn replay_life<'a>(
    ix: &Index<'a>,
    mission: &Mission,
    name: &str,
    epoch: u64,
    rec: &Outputs<'a>,
    robots: usize,
) -> Result<Life<'a>, NodeError> {
    let cut = ix.cut;
    let statuses: Vec<&ControllerStatus> = rec
        .statuses
        .iter()
        .filter(|s| s.header.tick < cut)
        .copied()
        .collect();
    let computed: BTreeSet<u64> = statuses.iter().map(|s| s.header.tick).collect();
    // Compared: the outputs of the ticks it computed (a tick without its status, the
    // life's last when it died between its commands and its status, names no phase).
    let recorded = rec
        .commands
        .iter()
        .map(|c| Msg::Command(c))
        .chain(rec.requests.iter().map(|r| Msg::Request(r)))
        .chain(statuses.iter().map(|s| Msg::Status(s)))
        .filter(|m| computed.contains(&header_of(m).0))
        .chain(
            rec.phases
                .iter()
                .filter(|p| p.header.tick < cut)
                .map(|p| Msg::Phase(p)),
        )
        .filter_map(|m| ix.topic_of(&m).map(|t| (t, m)));
    let life = Life::new(recorded, ix.keep);
    let mut io = MemoryIo::at(1_000_000);
    io.epoch = epoch;
    // A restarted phase owner resumes from the state its first phase names.
    if let Some(start) = rec.phases.first().filter(|p| p.header.seq == 0) {
        if let Some(s) = ix
            .state(start.header.tick)
            .filter(|_| start.header.tick > 0)
        {
            io.offer(tandem_bus::PLANT_STATE, *s);
        }
    }
    let node = ControllerNode::new(mission, name, ix.mode)?;
    let period = 1e9 / mission.rate_hz;
    let mut d = Driver {
        ix,
        node,
        io,
        t: 1_000_000,
        coop_wait_ns: (period * mission.faults.coop_wait_ticks as f64) as u64,
        stale_ns: (period * mission.faults.stale_ticks as f64) as u64,
        last_fresh: 1_000_000,
        life,
    };
    d.node.start(&mut d.io)?;
    d.t += 1_000;
    // The first command of each tick: the tick's own (a later one is a zero command).
    let mut first: HashMap<u64, &Command> = HashMap::new();
    for c in &rec.commands {
        first.entry(c.header.tick).or_insert(*c);
    }
    for ev in events(&statuses, &rec.commands, robots) {
        match ev {
            Event::Compute { k, phase_tick } => {
                d.compute(k, phase_tick, first.get(&k).copied())?;
            }
            Event::Zero => d.zero()?,
        }
    }
    d.drain();
    Ok(d.life)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Controller 0's status of state `k`, run in the phase stamped `p`.
    fn status(k: u64, p: u64) -> ControllerStatus {
        ControllerStatus {
            phase_tick: p,
            ..tandem_testkit::status(0, k)
        }
    }

    /// Robot 0's command of state `k`, at rest.
    fn command(k: u64) -> Command {
        tandem_testkit::command(0, k, 0.0)
    }

    #[test]
    fn a_repeated_tick_is_a_zero_batch_after_that_tick() {
        let statuses = [status(4, 4), status(5, 5)];
        let commands = [command(4), command(5), command(5)];
        let s: Vec<&ControllerStatus> = statuses.iter().collect();
        let c: Vec<&Command> = commands.iter().collect();
        assert_eq!(
            events(&s, &c, 1),
            [
                Event::Compute {
                    k: 4,
                    phase_tick: 4
                },
                Event::Compute {
                    k: 5,
                    phase_tick: 5
                },
                Event::Zero
            ]
        );
        // Two robots: one batch is both of them.
        let two = [command(4), command(4), command(4), command(4)];
        let two: Vec<&Command> = two.iter().collect();
        assert_eq!(
            events(&s[..1], &two, 2),
            [
                Event::Compute {
                    k: 4,
                    phase_tick: 4
                },
                Event::Zero
            ]
        );
    }
}
