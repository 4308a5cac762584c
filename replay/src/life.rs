//! One life (epoch) of a process: its recorded and replayed outputs, compared topic by
//! topic in send order.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use serde_json::Value;
use tandem_messages::Role;
use tandem_runtime::{Msg, Owned};

use crate::compare::{carry_measured, first_difference, header_of, tick_of, Difference};
use crate::recorded::Cut;
use crate::{ProcessReplay, ProcessReport};

/// What one life sent, as recorded and as replayed (each with its recording topic).
#[derive(Clone, Debug, Default)]
pub struct Life<'a> {
    /// The recorded outputs compared (send order), borrowed from the recording.
    pub recorded: Vec<(String, Msg<'a>)>,
    /// The replayed outputs (send order).
    pub replayed: Vec<(String, Owned)>,
}

/// Compared: the ticks, the first difference, the replayed outputs with the recorded
/// measurements carried.
struct Compared {
    ticks: BTreeSet<u64>,
    first: Option<Difference>,
    outputs: Vec<(String, Owned)>,
}

fn by_topic<T>(v: &[(String, T)]) -> BTreeMap<&str, Vec<&T>> {
    let mut out: BTreeMap<&str, Vec<&T>> = BTreeMap::new();
    for (t, m) in v {
        out.entry(t.as_str()).or_default().push(m);
    }
    out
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

/// Compares a life's outputs. A life's last tick may be partly recorded (it died while
/// sending it): replayed outputs past the recorded ones at or after that tick are no
/// difference; any other output on one side only is.
fn compare(life: Life<'_>) -> Compared {
    let rec = by_topic(&life.recorded);
    let rep = by_topic(&life.replayed);
    let last = life.recorded.iter().map(|(_, m)| header_of(m).0).max();
    let mut first: Option<Difference> = None;
    let mut keep = |d: Difference| {
        if first.as_ref().is_none_or(|f| d.tick < f.tick) {
            first = Some(d);
        }
    };
    let topics: BTreeSet<&str> = rec.keys().chain(rep.keys()).copied().collect();
    for topic in topics {
        let (r, p) = (
            rec.get(topic).map_or(&[][..], Vec::as_slice),
            rep.get(topic).map_or(&[][..], Vec::as_slice),
        );
        let diff = r
            .iter()
            .zip(p)
            .find_map(|(a, b)| first_difference(topic, &Owned::of(**a), b))
            .or_else(|| {
                if r.len() > p.len() {
                    let m = r[p.len()];
                    Some(missing(topic, header_of(m).0, "sent".into(), Value::Null))
                } else {
                    p.get(r.len())
                        .filter(|m| last.is_none_or(|l| tick_of(m) < l))
                        .map(|m| missing(topic, tick_of(m), Value::Null, "sent".into()))
                }
            });
        if let Some(d) = diff {
            keep(d);
        }
    }
    // Each replayed output carries the measurements of its recorded twin (same topic,
    // seq and tick).
    let twins: HashMap<(&str, u64, u64), &Msg<'_>> = life
        .recorded
        .iter()
        .map(|(t, m)| ((t.as_str(), header_of(m).1, header_of(m).0), m))
        .collect();
    let ticks = life.recorded.iter().map(|(_, m)| header_of(m).0).collect();
    drop(rec);
    drop(rep);
    let mut outputs = life.replayed;
    for (topic, m) in &mut outputs {
        if let Some(r) = twins.get(&(topic.as_str(), header_of(&m.as_msg()).1, tick_of(m))) {
            carry_measured(&Owned::of(**r), m);
        }
    }
    Compared {
        ticks,
        first,
        outputs,
    }
}

/// The report of `role` over its lives (oldest first).
pub fn report(role: &Role, lives: Vec<Life<'_>>, cut: Option<Cut>) -> ProcessReplay {
    let mut ticks = 0u64;
    let mut last_tick = None;
    let mut first = None;
    let mut outputs = Vec::new();
    let n = lives.len();
    for life in lives {
        let c = compare(life);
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

    fn borrowed(v: &[(String, Owned)]) -> Vec<(String, Msg<'_>)> {
        v.iter().map(|(t, m)| (t.clone(), m.as_msg())).collect()
    }

    #[test]
    fn equal_lives_are_identical_and_count_their_ticks() {
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5)];
        let life = Life {
            recorded: borrowed(&rec),
            replayed: vec![command(1, 0, 0.5), command(2, 1, 0.5)],
        };
        let r = report(&Role::controller("left"), vec![life], None).report;
        assert!(r.identical);
        assert_eq!((r.ticks, r.last_tick, r.lives), (2, Some(2), 1));
    }

    #[test]
    fn the_earliest_difference_is_reported_and_a_missing_output_is_one() {
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5), command(3, 2, 0.5)];
        let life = Life {
            recorded: borrowed(&rec),
            replayed: vec![command(1, 0, 0.5), command(2, 1, 0.7)],
        };
        let d = report(&Role::controller("left"), vec![life], None)
            .report
            .first_difference
            .unwrap();
        assert_eq!((d.tick, d.field.as_str()), (2, "qdot[0]"));
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5)];
        let life = Life {
            recorded: borrowed(&rec),
            replayed: vec![command(1, 0, 0.5)],
        };
        let d = report(&Role::controller("left"), vec![life], None)
            .report
            .first_difference
            .unwrap();
        assert_eq!((d.tick, d.field.as_str()), (2, "message"));
    }

    #[test]
    fn replayed_outputs_of_a_partly_recorded_last_tick_are_no_difference() {
        let rec = [command(1, 0, 0.5), command(2, 1, 0.5)];
        let life = Life {
            recorded: borrowed(&rec),
            replayed: vec![command(1, 0, 0.5), command(2, 1, 0.5), command(2, 2, 0.0)],
        };
        assert!(report(&Role::Plant, vec![life], None).report.identical);
        let rec = [command(1, 0, 0.5), command(3, 1, 0.5)];
        let life = Life {
            recorded: borrowed(&rec),
            replayed: vec![command(1, 0, 0.5), command(3, 1, 0.5), command(2, 2, 0.0)],
        };
        assert!(!report(&Role::Plant, vec![life], None).report.identical);
    }
}
