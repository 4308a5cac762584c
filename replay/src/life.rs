//! One life (epoch) of a process: its recorded outputs, and its replayed ones compared
//! with them topic by topic in send order as they come, so that a replay holds what it
//! replayed only when asked to keep it (`--record`).

use std::collections::{BTreeMap, BTreeSet};

use serde_json::Value;
use tandem_messages::Role;
use tandem_runtime::{Msg, Owned};

use crate::compare::{carry_measured, first_difference, header_of, tick_of, Difference};
use crate::recorded::Cut;
use crate::{ProcessReplay, ProcessReport};

/// One topic of a life: its recorded outputs, how many were replayed, the first
/// difference.
#[derive(Debug, Default)]
struct Stream<'a> {
    recorded: Vec<Msg<'a>>,
    replayed: usize,
    difference: Option<Difference>,
    /// The first replayed output past the recorded ones was judged; later ones change
    /// nothing.
    past_end: bool,
}

/// What one life sent as recorded, and the comparison of what it sends in replay.
#[derive(Debug, Default)]
pub struct Life<'a> {
    streams: BTreeMap<String, Stream<'a>>,
    /// The recorded outputs' ticks.
    ticks: BTreeSet<u64>,
    /// The life's last recorded tick.
    last: Option<u64>,
    /// The replayed outputs (send order), measured fields carried, when kept.
    outputs: Option<Vec<(String, Owned)>>,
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

impl<'a> Life<'a> {
    /// A life that sent `recorded` (send order, each with its recording topic); `keep`:
    /// hold the replayed outputs for [`ProcessReplay::outputs`].
    pub fn new(recorded: impl IntoIterator<Item = (String, Msg<'a>)>, keep: bool) -> Self {
        let mut life = Life {
            outputs: keep.then(Vec::new),
            ..Life::default()
        };
        for (topic, m) in recorded {
            let tick = header_of(&m).0;
            life.ticks.insert(tick);
            life.last = life.last.max(Some(tick));
            life.streams.entry(topic).or_default().recorded.push(m);
        }
        life
    }

    /// One replayed output, in send order. A life's last tick may be partly recorded (it
    /// died while sending it): a replayed output past the recorded ones at or after that
    /// tick is no difference; any other output on one side only is.
    pub fn push(&mut self, topic: String, mut m: Owned) {
        let last = self.last;
        let s = self.streams.entry(topic.clone()).or_default();
        let i = s.replayed;
        s.replayed += 1;
        match s.recorded.get(i) {
            Some(r) if s.difference.is_none() => {
                s.difference = first_difference(&topic, &Owned::of(*r), &m);
            }
            None if s.difference.is_none() && !s.past_end => {
                s.past_end = true;
                if last.is_none_or(|l| tick_of(&m) < l) {
                    let d = missing(&topic, tick_of(&m), Value::Null, "sent".into());
                    s.difference = Some(d);
                }
            }
            _ => {}
        }
        let Some(outputs) = &mut self.outputs else {
            return;
        };
        // The recorded twin (same seq and tick): in step, the one at the same place.
        let (tick, seq) = (tick_of(&m), header_of(&m.as_msg()).1);
        let twin = |r: &&Msg<'_>| header_of(r) == (tick, seq);
        if let Some(r) = s
            .recorded
            .get(i)
            .filter(twin)
            .or_else(|| s.recorded.iter().find(twin))
        {
            carry_measured(&Owned::of(*r), &mut m);
        }
        outputs.push((topic, m));
    }

    /// The ticks compared, the earliest difference, the outputs kept.
    fn finish(self) -> Compared {
        let mut first: Option<Difference> = None;
        for (topic, s) in self.streams {
            let d = s.difference.or_else(|| {
                let m = s.recorded.get(s.replayed)?;
                Some(missing(&topic, header_of(m).0, "sent".into(), Value::Null))
            });
            if let Some(d) = d.filter(|d| first.as_ref().is_none_or(|f| d.tick < f.tick)) {
                first = Some(d);
            }
        }
        Compared {
            ticks: self.ticks,
            first,
            outputs: self.outputs.unwrap_or_default(),
        }
    }
}

/// Compared: the ticks, the first difference, the replayed outputs kept.
struct Compared {
    ticks: BTreeSet<u64>,
    first: Option<Difference>,
    outputs: Vec<(String, Owned)>,
}

/// The report of `role` over its lives (oldest first).
pub fn report(role: &Role, lives: Vec<Life<'_>>, cut: Option<Cut>) -> ProcessReplay {
    let mut ticks = 0u64;
    let mut last_tick = None;
    let mut first = None;
    let mut outputs = Vec::new();
    let n = lives.len();
    for life in lives {
        let c = life.finish();
        ticks += c.ticks.len() as u64;
        last_tick = last_tick.max(c.ticks.last().copied());
        if first.is_none() {
            first = c.first;
        }
        outputs.extend(c.outputs);
    }
    ProcessReplay {
        report: ProcessReport {
            process: role.to_string(),
            ticks,
            identical: first.is_none(),
            first_difference: first,
            lives: n,
            last_tick,
            cut,
        },
        outputs,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_testkit::WithHeader;

    /// Robot 0's command of `tick`, sent `seq`-th, on its recorded topic.
    fn command(tick: u64, seq: u64, v: f64) -> (String, Owned) {
        let c = tandem_testkit::command(0, tick, v).with_seq(seq);
        ("/command/left".into(), Owned::Command(c))
    }

    /// A life that recorded `rec` and replays `replayed`.
    fn life(rec: &[(String, Owned)], replayed: Vec<(String, Owned)>) -> Life<'_> {
        let mut life = Life::new(rec.iter().map(|(t, m)| (t.clone(), m.as_msg())), false);
        for (t, m) in replayed {
            life.push(t, m);
        }
        life
    }

    #[test]
    fn equal_lives_are_identical_and_count_their_ticks() {
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5)];
        let l = life(&rec, vec![command(1, 0, 0.5), command(2, 1, 0.5)]);
        let r = report(&Role::controller("left"), vec![l], None).report;
        assert!(r.identical);
        assert_eq!((r.ticks, r.last_tick, r.lives), (2, Some(2), 1));
    }

    #[test]
    fn the_earliest_difference_is_reported_and_a_missing_output_is_one() {
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5), command(3, 2, 0.5)];
        let l = life(&rec, vec![command(1, 0, 0.5), command(2, 1, 0.7)]);
        let d = report(&Role::controller("left"), vec![l], None)
            .report
            .first_difference
            .unwrap();
        assert_eq!((d.tick, d.field.as_str()), (2, "qdot[0]"));
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5)];
        let l = life(&rec, vec![command(1, 0, 0.5)]);
        let d = report(&Role::controller("left"), vec![l], None)
            .report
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
        assert!(report(&Role::Plant, vec![l], None).report.identical);
        let rec = [command(1, 0, 0.5), command(3, 1, 0.5)];
        let l = life(
            &rec,
            vec![command(1, 0, 0.5), command(3, 1, 0.5), command(2, 2, 0.0)],
        );
        assert!(!report(&Role::Plant, vec![l], None).report.identical);
    }

    #[test]
    fn compared_outputs_are_dropped_and_kept_ones_carry_their_twins_clock_readings() {
        let mut rec = [command(1, 0, 0.5), command(2, 1, 0.5)];
        if let Owned::Command(c) = &mut rec[1].1 {
            c.header.stamp_ns = 77;
        }
        let l = life(&rec, vec![command(1, 0, 0.5), command(2, 1, 0.5)]);
        let r = report(&Role::Plant, vec![l], None);
        assert!(r.report.identical, "clock readings are not compared");
        assert!(r.outputs.is_empty(), "compared, not kept");
        let mut l = Life::new(rec.iter().map(|(t, m)| (t.clone(), m.as_msg())), true);
        for (t, m) in [command(1, 0, 0.5), command(2, 1, 0.5)] {
            l.push(t, m);
        }
        let r = report(&Role::Plant, vec![l], None);
        let stamps: Vec<u64> = r
            .outputs
            .iter()
            .map(|(_, m)| m.as_msg().header().stamp_ns)
            .collect();
        assert_eq!(stamps, [0, 77]);
    }
}
