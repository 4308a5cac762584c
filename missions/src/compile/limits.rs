//! The bounds of a run's times, rates and counts, and why each is what it is: a clock that
//! cannot overflow, a preallocation that fits in memory, a hang the supervisor can tell
//! from a slow tick. Every bound is checked when the config is loaded, so that no process
//! of a run starts with a value it cannot honour.

use std::ops::{Range, RangeInclusive};

use tandem_messages::protocol::HEARTBEAT_INTERVAL;
use toml::Spanned;

use crate::error::{ConfigError, Source};
use crate::model::FaultLimits;

/// The control step (s): 1 us to 1 s. Below, a mission's ticks outgrow every counter of
/// a run long before it ends; above, a joint moves further in one step than any task can
/// correct.
pub const DT_S: RangeInclusive<f64> = 1e-6..=1.0;

/// A mission's longest time (s): 10^6 s (11.6 days), so that its ticks and its clock in
/// nanoseconds stay far inside 64 bits.
pub const MAX_TIME_S: f64 = 1e6;

/// A fault limit's longest time (s): a day. A timer of the supervisor is a `Duration`
/// from these seconds.
pub const MAX_FAULT_S: f64 = 86_400.0;

/// The most ticks or restarts a fault limit counts.
pub const MAX_COUNT: u64 = 1_000_000;

/// The real-time rate (Hz). 10 Hz: a process sends its heartbeat between ticks, so a
/// period longer than the heartbeat interval (100 ms) would make a working process look
/// silent. 2 kHz: a period must hold a state's round trip to the arms' commands, whose p99
/// is about 200-300 us on two cores; at 2 kHz (500 us) the cooperative mission ran with
/// no deadline miss (docs/BENCHMARKS.md), at 4 kHz the period would be that round trip.
pub const RATE_HZ: RangeInclusive<f64> = 10.0..=2000.0;

/// A real-time run's most ticks: an hour at 1 kHz. The plant sets aside its timing samples
/// for every tick up front (8 bytes per tick and 56 per robot and tick, locked in memory
/// with the rest of the process): an hour of two robots is 430 MB of them.
pub const MAX_REALTIME_TICKS: f64 = 3.6e6;

/// `v` finite, above 0 and at most `max`, or an error naming it and the bound.
pub(super) fn positive_at_most(
    src: Source,
    v: &Spanned<f64>,
    key: &str,
    max: f64,
) -> Result<f64, ConfigError> {
    let x = *v.get_ref();
    if x.is_finite() && x > 0.0 && x <= max {
        return Ok(x);
    }
    Err(src.error(
        v.span(),
        key,
        format!("expected a number > 0 and at most {max} s, found {x}"),
    ))
}

/// `v` finite and within `range`, or an error naming it and the range.
pub(super) fn within(
    src: Source,
    v: &Spanned<f64>,
    key: &str,
    range: RangeInclusive<f64>,
    unit: &str,
) -> Result<f64, ConfigError> {
    let x = *v.get_ref();
    if x.is_finite() && range.contains(&x) {
        return Ok(x);
    }
    Err(src.error(
        v.span(),
        key,
        format!(
            "expected {} to {} {unit}, found {x}",
            range.start(),
            range.end()
        ),
    ))
}

/// A count of a fault limit: 1 to [`MAX_COUNT`].
pub(super) fn count(
    src: Source,
    v: &Option<Spanned<u64>>,
    key: &str,
    default: u64,
) -> Result<u64, ConfigError> {
    match v {
        None => Ok(default),
        Some(s) if (1..=MAX_COUNT).contains(s.get_ref()) => Ok(*s.get_ref()),
        Some(s) => Err(src.error(
            s.span(),
            key,
            format!(
                "expected an integer from 1 to {MAX_COUNT}, found {}",
                s.get_ref()
            ),
        )),
    }
}

/// The fault limits against each other: a hang timeout the heartbeat can meet, and a
/// backoff shorter than the window restarts are counted in. `spans` are those of the hang
/// timeout and the window (empty where unset).
pub(super) fn check_fault_limits(
    f: &FaultLimits,
    spans: (Range<usize>, Range<usize>),
    src: Source,
) -> Result<(), ConfigError> {
    let beat = HEARTBEAT_INTERVAL.as_secs_f64();
    if f.hang_timeout_s < 2.0 * beat {
        return Err(src.error(
            spans.0,
            "faults.hang_timeout_s",
            format!(
                "expected at least {} s (twice the heartbeat interval of {beat} s: one late \
                 heartbeat is no hang), found {} s",
                2.0 * beat,
                f.hang_timeout_s
            ),
        ));
    }
    if f.max_restarts > 1 && f.backoff_max_s >= f.restart_window_s {
        return Err(src.error(
            spans.1,
            "faults.restart_window_s",
            format!(
                "expected more than faults.backoff_max_s ({} s), found {} s: restarts further \
                 apart than the window are never counted together, so faults.max_restarts \
                 ({}) could never be reached",
                f.backoff_max_s, f.restart_window_s, f.max_restarts
            ),
        ));
    }
    Ok(())
}

/// What real time adds: a rate the stack can honour, a run whose timing samples fit in
/// memory, and a hang timeout longer than a heartbeat and two periods. `rate` is the
/// `rate_hz` key if set (else the rate is `1 / dt`), `max_time` and `hang` the keys' spans.
pub(super) fn check_realtime(
    rate: (&str, Range<usize>, f64),
    max_time: (Range<usize>, f64),
    hang: (Range<usize>, f64),
    src: Source,
) -> Result<(), ConfigError> {
    let (key, span, hz) = rate;
    if !RATE_HZ.contains(&hz) {
        return Err(src.error(
            span,
            key,
            format!(
                "real time runs at {} to {} Hz, found {hz} Hz (a period of {} s)",
                RATE_HZ.start(),
                RATE_HZ.end(),
                1.0 / hz
            ),
        ));
    }
    let ticks = (max_time.1 * hz).ceil();
    if ticks > MAX_REALTIME_TICKS {
        return Err(src.error(
            max_time.0,
            "mission.max_time_s",
            format!(
                "a real-time run of {ticks} ticks ({} s at {hz} Hz): at most {MAX_REALTIME_TICKS} \
                 (the plant sets aside its timing samples for every tick up front)",
                max_time.1
            ),
        ));
    }
    let least = HEARTBEAT_INTERVAL.as_secs_f64() + 2.0 / hz;
    if hang.1 < least {
        return Err(src.error(
            hang.0,
            "faults.hang_timeout_s",
            format!(
                "expected at least {least:.3} s in real time at {hz} Hz (the heartbeat \
                 interval and two periods), found {} s",
                hang.1
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn src() -> Source<'static> {
        Source {
            name: "m.toml",
            text: "a = 1\nb = 2\n",
        }
    }

    #[test]
    fn the_bounds_of_real_time_are_checked_in_order_rate_length_hang() {
        let ok = check_realtime(
            ("mission.rate_hz", 0..1, 1000.0),
            (6..7, 12.0),
            (0..0, 1.0),
            src(),
        );
        assert_eq!(ok, Ok(()));
        let e = check_realtime(
            ("mission.rate_hz", 6..7, 1e9),
            (0..0, 12.0),
            (0..0, 1.0),
            src(),
        )
        .unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (2, "mission.rate_hz"));
        assert!(
            e.message.contains("10 to 2000 Hz, found 1000000000 Hz"),
            "{e}"
        );
        let e = check_realtime(
            ("mission.dt", 0..1, 1000.0),
            (6..7, 1e6),
            (0..0, 1.0),
            src(),
        )
        .unwrap_err();
        assert_eq!(e.key, "mission.max_time_s");
        let e = check_realtime(
            ("mission.dt", 0..1, 10.0),
            (0..0, 12.0),
            (6..7, 0.25),
            src(),
        )
        .unwrap_err();
        assert!(
            e.message.contains("at least 0.300 s in real time at 10 Hz"),
            "{e}"
        );
        assert_eq!(e.key, "faults.hang_timeout_s");
    }

    #[test]
    fn a_hang_timeout_under_two_heartbeats_and_a_backoff_over_the_window_are_refused() {
        let at = || (6..7, 6..7);
        let ok = FaultLimits::default();
        assert_eq!(check_fault_limits(&ok, at(), src()), Ok(()));
        let hang = FaultLimits {
            hang_timeout_s: 0.001,
            ..ok
        };
        let e = check_fault_limits(&hang, at(), src()).unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (2, "faults.hang_timeout_s"));
        let window = FaultLimits {
            restart_window_s: 1.0,
            ..ok
        };
        let e = check_fault_limits(&window, at(), src()).unwrap_err();
        assert_eq!(e.key, "faults.restart_window_s");
        // One restart allowed: the window does not matter.
        let one = FaultLimits {
            max_restarts: 1,
            ..window
        };
        assert_eq!(check_fault_limits(&one, at(), src()), Ok(()));
    }
}
