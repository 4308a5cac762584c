//! Field-by-field comparison of a recorded output with its replay.
//!
//! Clock readings are measurements of the run, not computations: the send stamp of every
//! header, a command's `request_ns`, a velocity's `paired_ns`, the plant's lateness,
//! latency and stage times. Replay carries them from the recording and compares the rest.

use serde::Serialize;
use serde_json::Value;
use tandem_runtime::{Msg, Owned};

use crate::recorded::Parsed;

/// The first field in which two outputs differ.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Difference {
    /// The tick of the recorded output.
    pub tick: u64,
    /// The recording topic: `/command/left`.
    pub topic: String,
    /// The field path: `qdot[3]`, `header.seq`, or `message` when one side has none.
    pub field: String,
    /// The recorded value.
    pub recorded: Value,
    /// The replayed value.
    pub replayed: Value,
}

/// Copies the clock readings of `recorded` into `replayed` (see the module doc): the
/// send stamp of any payload, and the payloads' own measured fields.
pub fn carry_measured(recorded: &Parsed, replayed: &mut Parsed) {
    let stamp = recorded.header().stamp_ns;
    match (recorded, replayed) {
        (Parsed::State(r), Parsed::State(p)) => {
            p.header.stamp_ns = stamp;
            p.lateness_us = r.lateness_us;
            p.command_latency_us = r.command_latency_us;
            p.stage_us = r.stage_us;
        }
        (Parsed::Command(r), Parsed::Command(p)) => {
            p.header.stamp_ns = stamp;
            p.request_ns = r.request_ns;
        }
        (Parsed::Velocity(r), Parsed::Velocity(p)) => {
            p.header.stamp_ns = stamp;
            p.paired_ns = r.paired_ns;
        }
        (Parsed::Phase(_), Parsed::Phase(p)) => p.header.stamp_ns = stamp,
        (Parsed::Request(_), Parsed::Request(p)) => p.header.stamp_ns = stamp,
        (Parsed::Status(_), Parsed::Status(p)) => p.header.stamp_ns = stamp,
        _ => {}
    }
}

fn json(m: &Parsed) -> Value {
    serde_json::to_value(m.msg()).unwrap_or(Value::Null)
}

/// The tick in the header of `m`.
pub fn tick_of(m: &Owned) -> u64 {
    m.as_msg().header().tick
}

/// The tick and seq in the header of a borrowed payload.
pub fn header_of(m: &Msg<'_>) -> (u64, u64) {
    let h = m.header();
    (h.tick, h.seq)
}

/// The first differing field of `recorded` and `replayed` (measured fields carried), or
/// None when they are equal. Equal payloads take no JSON at all (the common case).
pub fn first_difference(topic: &str, recorded: &Parsed, replayed: &Parsed) -> Option<Difference> {
    let mut replayed = replayed.clone();
    carry_measured(recorded, &mut replayed);
    if bitwise_equal(recorded, &replayed) {
        return None;
    }
    let (r, p) = (json(recorded), json(&replayed));
    let (field, rv, pv) = first_leaf(&r, &p, String::new()).unwrap_or_else(|| {
        // Equal as JSON yet not bit for bit: a NaN, or -0.0 against 0.0.
        (
            "(bits)".into(),
            Value::String(format!("{recorded:?}")),
            Value::String(format!("{replayed:?}")),
        )
    });
    Some(Difference {
        tick: recorded.header().tick,
        topic: topic.to_string(),
        field,
        recorded: rv,
        replayed: pv,
    })
}

/// Equal as values, NaN equal to the same NaN: the payloads' `PartialEq` on floats, with
/// the debug text (which prints every float exactly) deciding when that says no.
fn bitwise_equal(a: &Parsed, b: &Parsed) -> bool {
    a == b || format!("{a:?}") == format!("{b:?}")
}

fn first_leaf(a: &Value, b: &Value, path: String) -> Option<(String, Value, Value)> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => x.iter().find_map(|(k, va)| {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            match y.get(k) {
                Some(vb) => first_leaf(va, vb, p),
                None => Some((p, va.clone(), Value::Null)),
            }
        }),
        // Fixed-size arrays leave out their unused tail: zeros, or not-reached ticks.
        (Value::Array(x), Value::Array(y)) => (0..x.len().max(y.len())).find_map(|i| {
            let unused = |v: &Value| unused_like(v, &path);
            let p = format!("{path}[{i}]");
            match (x.get(i), y.get(i)) {
                (Some(va), Some(vb)) => first_leaf(va, vb, p),
                (Some(va), None) => first_leaf(va, &unused(va), p),
                (None, Some(vb)) => first_leaf(&unused(vb), vb, p),
                (None, None) => None,
            }
        }),
        _ if a == b => None,
        _ => Some((path, a.clone(), b.clone())),
    }
}

/// The unused entry, of the shape of `v`, of the array at `path`.
fn unused_like(v: &Value, path: &str) -> Value {
    let field = path.rsplit('.').next().unwrap_or(path);
    if tandem_messages::trim::UNREACHED_FIELDS.contains(&field) {
        return Value::from(u64::MAX);
    }
    zero_like(v)
}

/// The unused entry of the shape of `v`: zeros where `v` has numbers.
fn zero_like(v: &Value) -> Value {
    match v {
        Value::Number(n) if n.is_f64() => Value::from(0.0),
        Value::Number(_) => Value::from(0),
        Value::Array(a) => Value::Array(a.iter().map(zero_like).collect()),
        Value::Object(o) => {
            Value::Object(o.iter().map(|(k, x)| (k.clone(), zero_like(x))).collect())
        }
        Value::Bool(_) => Value::Bool(false),
        Value::String(_) => Value::String(String::new()),
        Value::Null => Value::Null,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::{Command, PlantState};

    #[test]
    fn equal_outputs_have_no_difference_and_clock_readings_are_not_compared() {
        let mut a = Command::default();
        a.header.tick = 7;
        let mut b = a;
        b.header.stamp_ns = 99;
        b.request_ns = 5;
        assert_eq!(
            first_difference("/command/left", &Parsed::Command(a), &Parsed::Command(b)),
            None
        );
    }

    #[test]
    fn the_first_differing_field_is_named_with_both_values() {
        let mut a = Command::default();
        a.header.tick = 7;
        let mut b = a;
        b.qdot[3] = 0.5;
        b.qdot[5] = 0.25;
        let d =
            first_difference("/command/left", &Parsed::Command(a), &Parsed::Command(b)).unwrap();
        assert_eq!((d.tick, d.field.as_str()), (7, "qdot[3]"));
        assert_eq!(
            (d.recorded, d.replayed),
            (Value::from(0.0), Value::from(0.5))
        );
        let mut s = PlantState::default();
        let mut t = s;
        t.robots[1].q[0] = 1.0;
        s.lateness_us = 3.0;
        let d = first_difference(
            "/plant/state",
            &Parsed::State(Box::new(s)),
            &Parsed::State(Box::new(t)),
        )
        .unwrap();
        assert_eq!(d.field, "robots[1].q[0]");
    }

    #[test]
    fn an_action_not_started_on_one_side_reads_as_not_reached() {
        let a = tandem_messages::MissionPhase::default();
        let mut b = a;
        b.action_start_ticks[1] = 40;
        let d = first_difference("/mission/phase", &Parsed::Phase(a), &Parsed::Phase(b)).unwrap();
        assert_eq!(d.field, "action_start_ticks[1]");
        assert_eq!(
            (d.recorded, d.replayed),
            (Value::from(u64::MAX), Value::from(40))
        );
    }

    #[test]
    fn a_nan_equals_itself() {
        let mut a = Command::default();
        a.qdot[0] = f64::NAN;
        assert_eq!(
            first_difference("c", &Parsed::Command(a), &Parsed::Command(a)),
            None
        );
    }
}
