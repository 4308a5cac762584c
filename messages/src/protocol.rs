//! Protocol constants: the one definition of each, for every process and tool.

use std::time::Duration;

/// How many ticks apart two messages of a tick may be and still count as one pair.
///
/// "Ticks apart" is `hi - lo` of the messages' ticks: 0 is the very same tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PairingWindow {
    /// The largest `hi - lo` that still pairs.
    pub ticks: u64,
}

impl PairingWindow {
    /// Whether ticks `lo <= hi` pair.
    pub const fn pairs(self, lo: u64, hi: u64) -> bool {
        hi >= lo && hi - lo <= self.ticks
    }

    /// The lowest and highest of `ticks`, or `None` if there are none.
    pub fn span(ticks: impl IntoIterator<Item = u64>) -> Option<(u64, u64)> {
        ticks.into_iter().fold(None, |acc, t| match acc {
            None => Some((t, t)),
            Some((lo, hi)) => Some((lo.min(t), hi.max(t))),
        })
    }

    /// Whether all of `ticks` pair (false when there are none).
    pub fn all_pair(self, ticks: impl IntoIterator<Item = u64>) -> bool {
        Self::span(ticks).is_some_and(|(lo, hi)| self.pairs(lo, hi))
    }
}

/// A sender's newest epoch: a message from an earlier epoch (a process restarted since,
/// whose predecessor may still have samples in flight) is refused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NewestEpoch {
    epoch: u64,
}

impl NewestEpoch {
    /// Whether a message of `epoch` counts; a newer epoch becomes the newest.
    pub fn admits(&mut self, epoch: u64) -> bool {
        if epoch < self.epoch {
            return false;
        }
        self.epoch = epoch;
        true
    }
}

/// Real time: the coordinator pairs the arms' requests at most this far apart, and a
/// controller takes an answer computed from its own request's tick up to this many later.
pub const REQUEST_WINDOW: PairingWindow = PairingWindow { ticks: 2 };

/// Real time, while the object is held: the plant applies the arms' commands together only
/// this close (else it holds every arm: one moving alone pulls the object apart).
pub const COMMAND_WINDOW: PairingWindow = PairingWindow { ticks: 1 };

/// Lockstep with a recording: the plant stays at most this many ticks ahead of the logger,
/// well inside the subscriber buffers (a tick puts at most two samples on a topic).
pub const LOGGER_WINDOW: u64 = 32;

/// The logger reports its progress every this many recorded ticks.
pub const LOGGER_PROGRESS_EVERY: u64 = 8;

/// How often a process proves it is alive when it has nothing else to say.
pub const HEARTBEAT_INTERVAL: Duration = Duration::from_millis(100);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_pairs_ticks_at_most_its_width_apart() {
        let w = PairingWindow { ticks: 1 };
        assert!(w.pairs(5, 5) && w.pairs(5, 6));
        assert!(!w.pairs(5, 7) && !w.pairs(6, 5));
        assert!(w.all_pair([7, 6, 7]));
        assert!(!w.all_pair([7, 5]));
        assert!(!w.all_pair([]));
        assert_eq!(PairingWindow::span([4, 9, 6]), Some((4, 9)));
    }

    #[test]
    fn an_earlier_epoch_is_refused_once_a_newer_one_was_seen() {
        let mut e = NewestEpoch::default();
        assert!(e.admits(5) && e.admits(5));
        assert!(e.admits(9), "a restart");
        assert!(!e.admits(5), "the predecessor's late sample");
        assert!(e.admits(9));
    }
}
