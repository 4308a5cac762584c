//! On a host without the plant: whether the plant's host is gone. Its plant's states
//! cross the bridge at the run's rate; none for `faults.plant_host_timeout_s` since the
//! last one means that host (or every link to it) is gone for good, and this host ends its
//! part of the run rather than hold its arms forever. Before the first state nothing is
//! judged: the hosts of a deployment are started by hand, minutes apart if need be.

use std::time::Duration;

/// The plant's host, watched from another host.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlantHostWatch {
    timeout_ns: u64,
}

impl PlantHostWatch {
    /// Gone after `timeout` without a state.
    pub fn new(timeout: Duration) -> Self {
        Self {
            timeout_ns: u64::try_from(timeout.as_nanos()).unwrap_or(u64::MAX),
        }
    }

    /// At `now` (ns), with the plant last heard at `heard` (ns; `None`: never): how long it
    /// has been silent, once that is more than the timeout.
    pub fn gone(&self, now: u64, heard: Option<u64>) -> Option<Duration> {
        let silent = now.saturating_sub(heard?);
        (silent > self.timeout_ns).then(|| Duration::from_nanos(silent))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_plant_never_heard_is_waited_for() {
        let w = PlantHostWatch::new(Duration::from_secs(10));
        assert_eq!(w.gone(3_600 * S, None), None);
    }

    #[test]
    fn the_plant_is_gone_only_past_the_timeout_since_its_last_state() {
        let w = PlantHostWatch::new(Duration::from_secs(10));
        let heard = Some(100 * S);
        assert_eq!(w.gone(105 * S, heard), None);
        assert_eq!(w.gone(110 * S, heard), None, "exactly the timeout");
        assert_eq!(w.gone(111 * S, heard), Some(Duration::from_secs(11)));
        // A clock that went back (a heard time after now) is no silence.
        assert_eq!(w.gone(99 * S, heard), None);
    }
}
