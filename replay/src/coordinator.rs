//! The coordinator's lives replayed: each answer fed the arms' requests of its tick, each
//! phase the controllers' statuses of the tick before it.

use std::collections::BTreeSet;

use tandem_coordinator::CoordinatorNode;
use tandem_messages::{CoopVelocity, MissionPhase};
use tandem_missions::Mission;
use tandem_runtime::{MemoryIo, Msg, Process, Woken};

use crate::compare::tick_of;
use crate::index::{lives, Index};
use crate::life::Life;
use crate::NodeError;

/// What the coordinator did at one wake, by the tick of the inputs it used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Event {
    /// Answered the requests of tick `k`.
    Answer(u64),
    /// Sequenced tick `k` (its statuses): the phase of `k + 1`.
    Sequence(u64),
}

/// A life's wakes in tick order (an answer before the phase its tick's statuses give).
fn events(velocities: &[&CoopVelocity], phases: &[&MissionPhase]) -> Vec<Event> {
    let mut v: Vec<(u64, Event)> = velocities
        .iter()
        .map(|a| (a.header.tick, Event::Answer(a.header.tick)))
        .chain(
            phases
                .iter()
                .filter(|p| p.header.seq > 0)
                .map(|p| p.header.tick.saturating_sub(1))
                .map(|k| (k, Event::Sequence(k))),
        )
        .collect();
    v.sort();
    v.into_iter().map(|(_, e)| e).collect()
}

/// Every life of the coordinator.
pub fn replay<'a>(ix: &Index<'a>, mission: &Mission) -> Result<Vec<Life<'a>>, NodeError> {
    let rec = ix.recorded();
    let velocities = lives(rec.velocities.iter().map(|v| &v.msg));
    let phases = lives(rec.phases.iter().map(|p| &p.msg));
    let epochs: BTreeSet<u64> = velocities.keys().chain(phases.keys()).copied().collect();
    let empty_v = Vec::new();
    let empty_p = Vec::new();
    epochs
        .into_iter()
        .map(|e| {
            let v = velocities.get(&e).unwrap_or(&empty_v);
            let p = phases.get(&e).unwrap_or(&empty_p);
            replay_life(ix, mission, e, v, p)
        })
        .collect()
}

fn replay_life<'a>(
    ix: &Index<'a>,
    mission: &Mission,
    epoch: u64,
    velocities: &[&'a CoopVelocity],
    phases: &[&'a MissionPhase],
) -> Result<Life<'a>, NodeError> {
    let cut = ix.cut;
    let velocities: Vec<&CoopVelocity> = velocities
        .iter()
        .filter(|v| v.header.tick < cut)
        .copied()
        .collect();
    let phases: Vec<&MissionPhase> = phases
        .iter()
        .filter(|p| p.header.tick < cut)
        .copied()
        .collect();
    let mut io = MemoryIo::at(1_000_000);
    io.epoch = epoch;
    // A restarted coordinator resumes from the state its first phase names.
    if let Some(start) = phases.first().filter(|p| p.header.seq == 0) {
        if let Some(s) = ix
            .state(start.header.tick)
            .filter(|_| start.header.tick > 0)
        {
            io.offer(tandem_bus::PLANT_STATE, *s);
        }
    }
    let recorded = velocities
        .iter()
        .map(|v| Msg::Velocity(v))
        .chain(phases.iter().map(|p| Msg::Phase(p)))
        .filter_map(|m| ix.topic_of(&m).map(|t| (t, m)));
    let mut life = Life::new(recorded, ix.keep);
    let mut node = CoordinatorNode::new(mission, ix.mode);
    node.start(&mut io)?;
    compare_sent(ix, &mut io, &mut life);
    let arms = mission.robots.len() as u32;
    let controllers = mission.controllers().len() as u32;
    for ev in events(&velocities, &phases) {
        match ev {
            Event::Answer(k) => {
                for r in (0..arms).filter_map(|r| ix.request(r, k)) {
                    node.input(Msg::Request(r), &mut io)?;
                }
            }
            Event::Sequence(k) => {
                for s in (0..controllers).filter_map(|c| ix.status(c, k)) {
                    node.input(Msg::Status(s), &mut io)?;
                }
            }
        }
        io.now_ns += 1_000;
        node.wake(Woken::event_at(io.now_ns), &mut io)?;
        compare_sent(ix, &mut io, &mut life);
    }
    Ok(life)
}

/// Compares what the node sent (before the cut, payloads only).
fn compare_sent<'a>(ix: &Index<'a>, io: &mut MemoryIo, life: &mut Life<'a>) {
    for m in io.sent.drain(..).filter(|m| tick_of(m) < ix.cut) {
        if let Some(t) = ix.topic_of(&m.as_msg()) {
            life.push(t, m);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_and_phases_are_replayed_in_the_order_of_their_inputs_ticks() {
        let mut v = CoopVelocity::default();
        v.header.tick = 5;
        let mut start = MissionPhase::default();
        start.header.tick = 3;
        let mut p = start;
        p.header.seq = 1;
        p.header.tick = 5;
        let mut q = p;
        q.header.seq = 2;
        q.header.tick = 6;
        assert_eq!(
            events(&[&v], &[&start, &p, &q]),
            [Event::Sequence(4), Event::Answer(5), Event::Sequence(5)]
        );
    }
}
