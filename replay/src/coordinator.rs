//! The coordinator's lives replayed: each answer fed the arms' requests of its tick, each
//! phase the controllers' statuses of the tick before it.

use std::collections::BTreeMap;

use tandem_coordinator::CoordinatorNode;
use tandem_messages::Payload;
use tandem_missions::Mission;
use tandem_runtime::{MemoryIo, Mode, Msg, Process, Woken};

use crate::compare::tick_of;
use crate::life::Life;
use crate::window::Window;
use crate::{Feed, NodeError};

/// What the coordinator did at one wake, by the tick of the inputs it used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Event {
    /// Answered the requests of tick `k`.
    Answer(u64),
    /// Sequenced tick `k` (its statuses): the phase of `k + 1`.
    Sequence(u64),
}

/// One life's wakes at tick `k` (before the cut): an answer per velocity it sent of `k`,
/// then a sequencing per phase (after its first) it sent of `k + 1`. Pure.
fn events(epoch: u64, k: u64, cut: u64, w: &Window) -> Vec<Event> {
    let mine = |h: &tandem_messages::Header| h.epoch == epoch;
    let answers = w
        .velocities(k)
        .filter(|v| mine(v.header()) && k < cut)
        .map(|_| Event::Answer(k));
    let next = w
        .tick(k.saturating_add(1))
        .into_iter()
        .flat_map(|t| t.phases());
    let sequences = next
        .filter(|p| mine(&p.header) && p.header.seq > 0 && k.saturating_add(1) < cut)
        .map(|_| Event::Sequence(k));
    answers.chain(sequences).collect()
}

/// One life: its node, ports and comparison.
struct CoordinatorLife {
    node: CoordinatorNode,
    io: MemoryIo,
    life: Life,
}

/// The coordinator's lives, fed tick by tick.
pub struct Coordinator {
    mission: Mission,
    mode: Mode,
    /// The tick of each life's first phase (the survey's).
    starts: BTreeMap<u64, u64>,
    lives: BTreeMap<u64, CoordinatorLife>,
}

impl Coordinator {
    /// The coordinator of `mission`'s run (in `mode`), before any tick; `starts`: the
    /// tick of each life's first phase.
    pub fn new(mission: &Mission, mode: Mode, starts: BTreeMap<u64, u64>) -> Self {
        Self {
            mission: mission.clone(),
            mode,
            starts,
            lives: BTreeMap::new(),
        }
    }

    /// Tick `k`'s recorded velocities and phases, each into its life, a life started at
    /// its first message (`cut`: outputs from it on are not compared).
    pub fn record(&mut self, f: &Feed<'_>, k: u64) -> Result<(), NodeError> {
        let Some(tick) = f.w.tick(k) else {
            return Ok(());
        };
        let outputs: Vec<Msg<'_>> = tick
            .velocities()
            .map(Msg::Velocity)
            .chain(tick.phases().map(Msg::Phase))
            .collect();
        let mut started = Vec::new();
        for m in &outputs {
            let epoch = m.header().epoch;
            if !self.lives.contains_key(&epoch) {
                let l = self.start(f, epoch)?;
                self.lives.insert(epoch, l);
                started.push(epoch);
            }
        }
        for m in outputs.iter().filter(|_| k < f.cut) {
            let l = self.lives.get_mut(&m.header().epoch);
            if let (Some(l), Some(t)) = (l, f.names.topic_of(m)) {
                l.life.record(&t, *m);
            }
        }
        for e in started {
            if let Some(l) = self.lives.get_mut(&e) {
                compare_sent(f, &mut l.io, &mut l.life);
            }
        }
        Ok(())
    }

    /// A life started at its first message: a restarted coordinator resumes from the
    /// state its first phase names.
    fn start(&self, f: &Feed<'_>, epoch: u64) -> Result<CoordinatorLife, NodeError> {
        let mut io = MemoryIo::at(1_000_000);
        io.epoch = epoch;
        if let Some(t) = self.starts.get(&epoch).copied().filter(|&t| t < f.cut) {
            if let Some(s) = f.w.state(t).filter(|_| t > 0) {
                io.offer(tandem_bus::PLANT_STATE, *s);
            }
        }
        let mut node = CoordinatorNode::new(&self.mission, self.mode);
        node.start(&mut io)?;
        Ok(CoordinatorLife {
            node,
            io,
            life: Life::new(f.keep),
        })
    }

    /// Replays tick `k` in every life.
    pub fn replay(&mut self, f: &Feed<'_>, k: u64) -> Result<(), NodeError> {
        let w = f.w;
        let arms = self.mission.robots.len() as u32;
        let controllers = self.mission.controllers().len() as u32;
        for (&epoch, l) in &mut self.lives {
            for ev in events(epoch, k, f.cut, w) {
                match ev {
                    Event::Answer(k) => {
                        for r in (0..arms).filter_map(|r| w.request(r, k)) {
                            l.node.input(Msg::Request(r), &mut l.io)?;
                        }
                    }
                    Event::Sequence(k) => {
                        for s in (0..controllers).filter_map(|c| w.status(c, k)) {
                            l.node.input(Msg::Status(s), &mut l.io)?;
                        }
                    }
                }
                l.io.now_ns += 1_000;
                l.node.wake(Woken::event_at(l.io.now_ns), &mut l.io)?;
                compare_sent(f, &mut l.io, &mut l.life);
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

    /// Every life, oldest first.
    pub fn finish(self) -> Vec<Life> {
        self.lives.into_values().map(|l| l.life).collect()
    }
}

/// Compares what the node sent (before the cut, payloads only).
fn compare_sent(f: &Feed<'_>, io: &mut MemoryIo, life: &mut Life) {
    for m in io.sent.iter().filter(|m| tick_of(m) < f.cut) {
        if let Some(t) = f.names.topic_of(&m.as_msg()) {
            life.push(t, m.as_msg());
        }
    }
    io.sent.clear();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recorded::Parsed;
    use tandem_messages::{CoopVelocity, MissionPhase};

    #[test]
    fn answers_and_phases_are_replayed_in_the_order_of_their_inputs_ticks() {
        let mut w = Window::default();
        let mut v = CoopVelocity::default();
        v.header.tick = 5;
        w.insert(0, Parsed::Velocity(Box::new(v)));
        let mut start = MissionPhase::default();
        start.header.tick = 3;
        let mut p = start;
        p.header.seq = 1;
        p.header.tick = 5;
        let mut q = p;
        q.header.seq = 2;
        q.header.tick = 6;
        for x in [start, p, q] {
            w.insert(1, Parsed::Phase(x));
        }
        let at = |k| events(0, k, u64::MAX, &w);
        assert_eq!(at(2), [], "the first phase is the start's");
        assert_eq!(at(4), [Event::Sequence(4)]);
        assert_eq!(at(5), [Event::Answer(5), Event::Sequence(5)]);
        assert_eq!(
            events(0, 5, 6, &w),
            [Event::Answer(5)],
            "the phase of 6 is cut"
        );
        assert_eq!(events(1, 5, u64::MAX, &w), [], "another life's");
    }
}
