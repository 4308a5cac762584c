//! One life (epoch) of a process: its recorded outputs as the recording gives them, and
//! its replayed ones, each compared with its recorded twin of the same topic and seq
//! (send order) as soon as both are there. An output is held only until its twin comes,
//! and a replayed one after that only when asked to keep it (`--record`), so a life's
//! memory does not grow with its length. (Seqs, not ticks, order a life's outputs: a
//! restarted coordinator sends the phase of the state it resumed from before it
//! sequences the tick before that.)

use std::collections::{BTreeMap, VecDeque};

use serde_json::Value;
use tandem_messages::Role;
use tandem_runtime::Msg;

use crate::compare::{carry_measured, first_difference, header_of, Difference};
use crate::recorded::{Cut, Parsed};
use crate::ProcessReport;

/// The most outputs of one topic held waiting for their twins. A replay sends each
/// output while its tick is replayed, so only a replay that stopped sending on a topic
/// (or sends what was never recorded) gets here: the oldest waiting is the difference.
const MOST_WAITING: usize = 4096;

/// One topic of a life: the outputs waiting for their twins (with their seqs), the first
/// difference (by seq).
#[derive(Debug, Default)]
struct Stream {
    recorded: Vec<(u64, Parsed)>,
    /// Replayed outputs, with their place in the kept outputs.
    replayed: Vec<(u64, Parsed, Option<usize>)>,
    difference: Option<(u64, Difference)>,
}

impl Stream {
    fn differ(&mut self, seq: u64, d: Difference) {
        if self.difference.as_ref().is_none_or(|(s, _)| seq < *s) {
            self.difference = Some((seq, d));
        }
    }

    /// Compares the twins of `seq` if both are there; the replayed one's clock readings
    /// carried into its kept copy.
    fn compare(&mut self, topic: &str, seq: u64, kept: Option<(&mut VecDeque<Parsed>, usize)>) {
        let r = self.recorded.iter().position(|x| x.0 == seq);
        let p = self.replayed.iter().position(|x| x.0 == seq);
        let (Some(r), Some(p)) = (r, p) else {
            return;
        };
        let (_, r) = self.recorded.swap_remove(r);
        let (_, m, at) = self.replayed.swap_remove(p);
        let place = kept
            .zip(at)
            .and_then(|((k, taken), at)| k.get_mut(at.checked_sub(taken)?));
        if let Some(place) = place.filter(|_| r.header().tick == m.header().tick) {
            carry_measured(&r, place);
        }
        if let Some(d) = first_difference(topic, &r, &m) {
            self.differ(seq, d);
        }
    }
}

/// The entry of the smallest seq in `v`.
fn oldest<T>(v: &[(u64, T)]) -> Option<&(u64, T)> {
    v.iter().min_by_key(|x| x.0)
}

fn missing(topic: &str, tick: u64, recorded: Value, replayed: Value) -> Difference {
    Difference {
        tick,
        topic: topic.to_string(),
        field: "message".into(),
        recorded,
        replayed,
    }
}

/// What one life sent as recorded, and the comparison of what it sends in replay.
#[derive(Debug, Default)]
pub struct Life {
    streams: BTreeMap<String, Stream>,
    /// The recorded outputs' ticks, counted.
    ticks: u64,
    /// The life's last recorded tick.
    last: Option<u64>,
    /// The replayed outputs not yet taken (send order), measured fields carried as their
    /// twins come, when kept; `taken`: how many were taken before them.
    outputs: Option<VecDeque<Parsed>>,
    taken: usize,
}

impl Life {
    /// A life that has recorded nothing yet; `keep`: hold the replayed outputs until
    /// [`Life::take`] takes them.
    pub fn new(keep: bool) -> Self {
        Life {
            outputs: keep.then(VecDeque::new),
            ..Life::default()
        }
    }

    /// Takes the kept outputs, oldest first, up to the first of tick `before` or later (its
    /// recorded twin may not have come yet).
    pub fn take(&mut self, before: u64, out: &mut Vec<Parsed>) {
        let Some(kept) = &mut self.outputs else {
            return;
        };
        while kept.front().is_some_and(|m| m.header().tick < before) {
            out.extend(kept.pop_front());
            self.taken += 1;
        }
    }

    /// The stream of `topic` (its name copied only the first time).
    fn stream(&mut self, topic: &str) -> &mut Stream {
        if !self.streams.contains_key(topic) {
            self.streams.insert(topic.to_string(), Stream::default());
        }
        self.streams.get_mut(topic).expect("inserted above")
    }

    /// One recorded output on `topic` (ticks never decrease: the second pass gives a
    /// life its ticks in order).
    pub fn record(&mut self, topic: &str, m: Msg<'_>) {
        let (tick, seq) = header_of(&m);
        if self.last.is_none_or(|l| tick > l) {
            self.ticks += 1;
            self.last = Some(tick);
        }
        let Some(p) = Parsed::of_msg(m) else {
            return;
        };
        let mut kept = self.outputs.take();
        let taken = self.taken;
        let s = self.stream(topic);
        s.recorded.push((seq, p));
        s.compare(topic, seq, kept.as_mut().map(|k| (k, taken)));
        if s.recorded.len() > MOST_WAITING {
            if let Some((seq, r)) = oldest(&s.recorded) {
                let d = missing(topic, r.header().tick, "sent".into(), Value::Null);
                s.differ(*seq, d);
            }
            s.recorded.clear();
        }
        self.outputs = kept;
    }

    /// One replayed output, in send order. A life's last tick may be partly recorded (it
    /// died while sending it): a replayed output without a recorded twin at or after that
    /// tick is no difference; any other output on one side only is.
    pub fn push(&mut self, topic: String, m: Msg<'_>) {
        let Some(p) = Parsed::of_msg(m) else {
            return;
        };
        let seq = header_of(&m).1;
        let mut kept = self.outputs.take();
        let taken = self.taken;
        let at = kept.as_mut().map(|k| {
            k.push_back(p.clone());
            taken + k.len() - 1
        });
        let s = self.stream(&topic);
        s.replayed.push((seq, p, at));
        s.compare(&topic, seq, kept.as_mut().map(|k| (k, taken)));
        if s.replayed.len() > MOST_WAITING {
            if let Some((seq, m, _)) = s.replayed.iter().min_by_key(|x| x.0) {
                let d = missing(&topic, m.header().tick, Value::Null, "sent".into());
                s.differ(*seq, d);
            }
            s.replayed.clear();
        }
        self.outputs = kept;
    }

    /// The ticks compared, the earliest difference, the outputs kept.
    fn finish(self) -> Compared {
        let mut first: Option<Difference> = None;
        let last = self.last;
        for (topic, mut s) in self.streams {
            if let Some((seq, r)) = oldest(&s.recorded) {
                let d = missing(&topic, r.header().tick, "sent".into(), Value::Null);
                s.differ(*seq, d);
            }
            let early = s
                .replayed
                .iter()
                .filter(|(_, m, _)| last.is_none_or(|l| m.header().tick < l))
                .min_by_key(|x| x.0);
            if let Some((seq, m, _)) = early {
                let d = missing(&topic, m.header().tick, Value::Null, "sent".into());
                s.differ(*seq, d);
            }
            let d = s.difference.map(|(_, d)| d);
            if let Some(d) = d.filter(|d| first.as_ref().is_none_or(|f| d.tick < f.tick)) {
                first = Some(d);
            }
        }
        Compared {
            ticks: self.ticks,
            last,
            first,
        }
    }
}

/// Compared: the ticks, the first difference.
struct Compared {
    ticks: u64,
    last: Option<u64>,
    first: Option<Difference>,
}

/// The report of `role` over its lives (oldest first).
pub fn report(role: &Role, lives: Vec<Life>, cut: Option<Cut>) -> ProcessReport {
    let mut ticks = 0u64;
    let mut last_tick = None;
    let mut first = None;
    let n = lives.len();
    for life in lives {
        let c = life.finish();
        ticks += c.ticks;
        last_tick = last_tick.max(c.last);
        if first.is_none() {
            first = c.first;
        }
    }
    ProcessReport {
        process: role.to_string(),
        ticks,
        identical: first.is_none(),
        first_difference: first,
        lives: n,
        last_tick,
        cut,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_testkit::WithHeader;

    /// Robot 0's command of `tick`, sent `seq`-th, on its recorded topic.
    fn command(tick: u64, seq: u64, v: f64) -> (String, Parsed) {
        let c = tandem_testkit::command(0, tick, v).with_seq(seq);
        ("/command/left".into(), Parsed::Command(c))
    }

    /// A life that recorded `rec` and replays `replayed`.
    fn life(rec: &[(String, Parsed)], replayed: Vec<(String, Parsed)>) -> Life {
        let mut life = Life::new(false);
        for (t, m) in rec {
            life.record(t, m.msg());
        }
        for (t, m) in replayed {
            life.push(t, m.msg());
        }
        life
    }

    #[test]
    fn equal_lives_are_identical_and_count_their_ticks() {
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5)];
        let l = life(&rec, vec![command(1, 0, 0.5), command(2, 1, 0.5)]);
        let r = report(&Role::controller("left"), vec![l], None);
        assert!(r.identical);
        assert_eq!((r.ticks, r.last_tick, r.lives), (2, Some(2), 1));
    }

    #[test]
    fn the_earliest_difference_is_reported_and_a_missing_output_is_one() {
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5), command(3, 2, 0.5)];
        let l = life(&rec, vec![command(1, 0, 0.5), command(2, 1, 0.7)]);
        let d = report(&Role::controller("left"), vec![l], None)
            .first_difference
            .unwrap();
        assert_eq!((d.tick, d.field.as_str()), (2, "qdot[0]"));
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5)];
        let l = life(&rec, vec![command(1, 0, 0.5)]);
        let d = report(&Role::controller("left"), vec![l], None)
            .first_difference
            .unwrap();
        assert_eq!((d.tick, d.field.as_str()), (2, "message"));
    }

    #[test]
    fn replayed_outputs_of_a_partly_recorded_last_tick_are_no_difference() {
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5)];
        let l = life(
            &rec,
            vec![command(1, 0, 0.5), command(2, 1, 0.5), command(2, 2, 0.0)],
        );
        assert!(report(&Role::Plant, vec![l], None).identical);
        let rec = [command(1, 0, 0.5), command(3, 1, 0.5)];
        let l = life(
            &rec,
            vec![command(1, 0, 0.5), command(3, 1, 0.5), command(2, 2, 0.0)],
        );
        assert!(!report(&Role::Plant, vec![l], None).identical);
    }

    #[test]
    fn compared_outputs_are_dropped_and_kept_ones_carry_their_twins_clock_readings() {
        let mut rec = [command(1, 0, 0.5), command(2, 1, 0.5)];
        if let Parsed::Command(c) = &mut rec[1].1 {
            c.header.stamp_ns = 77;
        }
        let mut l = life(&rec, vec![command(1, 0, 0.5), command(2, 1, 0.5)]);
        let mut taken = Vec::new();
        l.take(u64::MAX, &mut taken);
        assert!(taken.is_empty(), "compared, not kept");
        assert!(
            report(&Role::Plant, vec![l], None).identical,
            "clock readings are not compared"
        );
        let mut l = Life::new(true);
        // The replayed output of tick 2 comes before its recorded twin.
        l.record(&rec[0].0, rec[0].1.msg());
        for (t, m) in [command(1, 0, 0.5), command(2, 1, 0.5)] {
            l.push(t, m.msg());
        }
        l.take(2, &mut taken);
        assert_eq!(
            taken.len(),
            1,
            "tick 2 is not taken before its twin could come"
        );
        l.record(&rec[1].0, rec[1].1.msg());
        l.take(3, &mut taken);
        let stamps: Vec<u64> = taken.iter().map(|m| m.header().stamp_ns).collect();
        assert_eq!(stamps, [0, 77]);
    }

    #[test]
    fn twins_are_found_by_seq_whatever_order_their_ticks_come_in() {
        // A restarted coordinator: its first phase (seq 0) is of tick 5, its next (seq 1)
        // of tick 4, the tick before the state it resumed from.
        let rec = [command(5, 0, 0.5), command(4, 1, 0.5)];
        let mut l = Life::new(false);
        l.record(&rec[1].0, rec[1].1.msg());
        l.push(rec[0].0.clone(), rec[0].1.msg());
        l.push(rec[1].0.clone(), rec[1].1.msg());
        l.record(&rec[0].0, rec[0].1.msg());
        let r = report(&Role::Coordinator, vec![l], None);
        assert!(r.identical, "{r:?}");
        assert_eq!(r.ticks, 2);
    }
}
