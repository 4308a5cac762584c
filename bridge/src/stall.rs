//! A write to the wire that does not return. Zenoh 1.10's low-latency transport holds the
//! link's lock while it writes a sample, with no timeout; when a cut fills the sockets,
//! that write blocks, the expired session cannot close (closing needs the lock) and the
//! hosts never meet again (docs/DEPLOY.md). A write blocked for longer than the lease
//! allows is that wedge: the bridge then fails, and its supervisor restarts it with a new
//! session, as after a kill.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// When the write in progress began, in ns of the run's clock (0: none), set by the
/// sending threads and read by the watcher.
#[derive(Debug, Default)]
pub struct Writing(AtomicU64);

impl Writing {
    /// A write begins at `now_ns`.
    pub fn begin(&self, now_ns: u64) {
        self.0.store(now_ns.max(1), Ordering::Release);
    }

    /// The write returned.
    pub fn end(&self) {
        self.0.store(0, Ordering::Release);
    }

    /// When the write in progress began, if one is.
    pub fn since(&self) -> Option<u64> {
        Some(self.0.load(Ordering::Acquire)).filter(|&t| t != 0)
    }
}

/// What the watcher decides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// No write, or one blocked for less than the limit.
    Flowing,
    /// A write blocked for `blocked` (at least the limit).
    Wedged {
        /// How long it has been blocked.
        blocked: Duration,
    },
}

/// The limit on one write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stall {
    limit: Duration,
}

impl Stall {
    /// Twice Zenoh's lease: a session whose peer went silent has expired by one lease,
    /// and one that can close has closed (its write then fails rather than blocks); a
    /// write still blocked a lease later is held by the wedge. A cut shorter than the
    /// lease blocks a write for less, and the link comes back by itself.
    pub fn after_lease(lease: Duration) -> Self {
        Self { limit: 2 * lease }
    }

    /// The limit.
    pub fn limit(&self) -> Duration {
        self.limit
    }

    /// Whether the write that began `since` (if any) is wedged at `now_ns`.
    pub fn step(&self, now_ns: u64, since: Option<u64>) -> Verdict {
        let Some(since) = since else {
            return Verdict::Flowing;
        };
        let blocked = Duration::from_nanos(now_ns.saturating_sub(since));
        if blocked >= self.limit {
            Verdict::Wedged { blocked }
        } else {
            Verdict::Flowing
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_write_blocked_past_twice_the_lease_is_a_wedge_and_a_shorter_one_is_not() {
        let stall = Stall::after_lease(Duration::from_secs(1));
        assert_eq!(stall.limit(), Duration::from_secs(2));
        assert_eq!(stall.step(100 * S, None), Verdict::Flowing);
        assert_eq!(stall.step(100 * S, Some(99 * S)), Verdict::Flowing);
        assert_eq!(stall.step(100 * S, Some(100 * S + 5)), Verdict::Flowing);
        assert_eq!(
            stall.step(100 * S, Some(97 * S)),
            Verdict::Wedged {
                blocked: Duration::from_secs(3)
            }
        );
    }

    #[test]
    fn a_write_in_progress_is_seen_until_it_returns() {
        let w = Writing::default();
        assert_eq!(w.since(), None);
        w.begin(0);
        assert_eq!(w.since(), Some(1), "a write at time 0 is still a write");
        w.begin(7 * S);
        assert_eq!(w.since(), Some(7 * S));
        w.end();
        assert_eq!(w.since(), None);
    }
}
