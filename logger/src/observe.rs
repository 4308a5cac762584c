//! The decisions of a recorder attached to a running stack (`tandem record`): whether it
//! fell behind, when it ends (which topics it keeps is the recording's
//! [`TopicFilter`](tandem_recording::TopicFilter)). Small pure types; the [`Logger`] node
//! applies them.
//!
//! [`Logger`]: crate::Logger

use std::path::PathBuf;
use std::time::Duration;

/// How long an observer keeps draining after the plant's shutdown event, for the last
/// messages still on their way.
pub const SHUTDOWN_DRAIN: Duration = Duration::from_millis(200);

/// How long a logger whose supervisor died waits for the plant's shutdown event at most
/// (the plant stops within a tick or two of the same signal; this bounds a dead plant).
pub const ORPHAN_GRACE: Duration = Duration::from_secs(1);

/// How often an observer looks at its status and at the run's root (not in the hot path).
pub const STATUS_EVERY: Duration = Duration::from_millis(100);

/// Plant-state ticks missing between consecutive received states: the recorder fell
/// behind (the plant never waits for an observer).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickGaps {
    last: Option<u64>,
    /// States missing so far.
    pub dropped: u64,
    /// Gaps (runs of missing states) so far.
    pub gaps: u64,
}

impl TickGaps {
    /// A state of `tick` was received. An older or repeated tick (history after a restart)
    /// is no gap.
    pub fn see(&mut self, tick: u64) {
        if let Some(last) = self.last {
            if tick <= last {
                return;
            }
            if tick > last + 1 {
                self.dropped += tick - last - 1;
                self.gaps += 1;
            }
        }
        self.last = Some(tick);
    }
}

/// Why an observer stopped recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EndReason {
    /// The plant's shutdown event came (and the drain after it passed, or the root went).
    RunEnded,
    /// The run's iceoryx2 root directory disappeared.
    RootGone,
    /// `--duration` passed.
    Duration,
}

impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EndReason::RunEnded => "the run ended",
            EndReason::RootGone => "the run's root disappeared",
            EndReason::Duration => "the duration passed",
        })
    }
}

/// When an observer's recording ends (times on the monotonic clock, ns).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EndWatch {
    duration_ns: Option<u64>,
    started_ns: Option<u64>,
    shutdown_ns: Option<u64>,
    root_gone: bool,
}

impl EndWatch {
    /// Ends after `duration` (None: at the run's end only).
    pub fn new(duration: Option<Duration>) -> Self {
        Self {
            duration_ns: duration.map(|d| d.as_nanos() as u64),
            ..Self::default()
        }
    }

    /// The recording started at `now_ns`.
    pub fn start(&mut self, now_ns: u64) {
        self.started_ns = Some(now_ns);
    }

    /// The plant's shutdown event came at `now_ns` (the first one counts).
    pub fn shutdown(&mut self, now_ns: u64) {
        self.shutdown_ns.get_or_insert(now_ns);
    }

    /// The run's root is gone.
    pub fn root_gone(&mut self) {
        self.root_gone = true;
    }

    /// Seconds recorded at `now_ns`.
    pub fn elapsed_s(&self, now_ns: u64) -> f64 {
        self.started_ns
            .map_or(0.0, |s| now_ns.saturating_sub(s) as f64 * 1e-9)
    }

    /// Whether the recording is over at `now_ns`, and why.
    pub fn done(&self, now_ns: u64) -> Option<EndReason> {
        let drain = SHUTDOWN_DRAIN.as_nanos() as u64;
        if self
            .shutdown_ns
            .is_some_and(|s| self.root_gone || now_ns >= s + drain)
        {
            return Some(EndReason::RunEnded);
        }
        if self.root_gone {
            return Some(EndReason::RootGone);
        }
        match (self.started_ns, self.duration_ns) {
            (Some(s), Some(d)) if now_ns >= s + d => Some(EndReason::Duration),
            _ => None,
        }
    }
}

/// When the run's logger ends after its supervisor died: everyone got the signal at once,
/// and the plant's last state and shutdown event may still be on their way. It ends
/// [`SHUTDOWN_DRAIN`] after the plant's shutdown (at once if that came long before), or
/// [`ORPHAN_GRACE`] after it learned of the death, whichever is first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Linger {
    shutdown_ns: Option<u64>,
    orphaned: Option<EndWatch>,
}

impl Linger {
    /// The plant's shutdown event came at `now_ns` (the first one counts).
    pub fn shutdown(&mut self, now_ns: u64) {
        self.shutdown_ns.get_or_insert(now_ns);
        if let Some(w) = &mut self.orphaned {
            w.shutdown(now_ns);
        }
    }

    /// The supervisor's death was learned at `now_ns` (the first time counts).
    pub fn orphaned(&mut self, now_ns: u64) {
        if self.orphaned.is_some() {
            return;
        }
        let mut w = EndWatch::new(Some(ORPHAN_GRACE));
        w.start(now_ns);
        if let Some(s) = self.shutdown_ns {
            w.shutdown(s);
        }
        self.orphaned = Some(w);
    }

    /// Whether it is orphaned and may end now.
    pub fn done(&self, now_ns: u64) -> bool {
        self.orphaned.is_some_and(|w| w.done(now_ns).is_some())
    }
}

/// What an observer reports on its status line.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RecordStatus {
    /// Messages written.
    pub messages: u64,
    /// Bytes of the file so far.
    pub bytes: u64,
    /// Topics with at least one message.
    pub topics: usize,
    /// Seconds recorded.
    pub seconds: f64,
    /// Plant states missed so far.
    pub dropped: u64,
    /// The last status: the recording is over.
    pub done: bool,
}

/// Shows an observer's status (its live status line).
pub type StatusFn = Box<dyn FnMut(&RecordStatus)>;

/// How a [`Logger`](crate::Logger) records as an observer of a run: it publishes nothing
/// (no progress: it never paces the plant) and ends on its own.
pub struct Observe {
    /// Its observer name (unique per recorder in a run).
    pub name: String,
    /// The run's iceoryx2 root: when it disappears the run is over.
    pub root: PathBuf,
    /// Record at most this long.
    pub duration: Option<Duration>,
    /// Called with the status at most every [`STATUS_EVERY`], and once at the end.
    pub status: Option<StatusFn>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_count_missing_ticks_but_not_repeats() {
        let mut g = TickGaps::default();
        for t in [5, 6, 7, 7, 6, 10, 11, 13] {
            g.see(t);
        }
        assert_eq!((g.dropped, g.gaps), (3, 2)); // 8, 9 and 12
    }

    #[test]
    fn an_orphaned_logger_ends_after_the_plants_shutdown_or_the_grace() {
        const MS: u64 = 1_000_000;
        let drain = SHUTDOWN_DRAIN.as_nanos() as u64;
        let grace = ORPHAN_GRACE.as_nanos() as u64;
        let mut l = Linger::default();
        l.shutdown(5 * MS);
        assert!(!l.done(10_000 * MS), "never while the supervisor lives");
        l.orphaned(10_000 * MS);
        assert!(l.done(10_000 * MS), "the plant shut down long before");

        let mut l = Linger::default();
        l.orphaned(0);
        assert!(!l.done(MS));
        l.shutdown(2 * MS);
        assert!(!l.done(2 * MS + drain - 1), "draining its last messages");
        assert!(l.done(2 * MS + drain));

        let mut l = Linger::default();
        l.orphaned(0);
        l.orphaned(grace); // the first time counts
        assert!(!l.done(grace - 1));
        assert!(l.done(grace), "a dead plant sends nothing");
    }

    #[test]
    fn it_ends_after_the_drain_the_root_or_the_duration() {
        const S: u64 = 1_000_000_000;
        let mut w = EndWatch::new(Some(Duration::from_secs(10)));
        w.start(S);
        assert_eq!(w.done(5 * S), None);
        assert_eq!(w.done(11 * S), Some(EndReason::Duration));
        w.shutdown(3 * S);
        w.shutdown(4 * S); // the first one counts
        assert_eq!(w.done(3 * S + 100_000_000), None, "still draining");
        assert_eq!(w.done(3 * S + 200_000_000), Some(EndReason::RunEnded));
        // The run's teardown may remove the root during the drain: the run still ended.
        let mut early = w;
        early.root_gone();
        assert_eq!(early.done(3 * S + 1), Some(EndReason::RunEnded));
        let mut w = EndWatch::new(None);
        w.start(0);
        assert_eq!(w.done(1000 * S), None);
        w.root_gone();
        assert_eq!(w.done(1000 * S), Some(EndReason::RootGone));
        assert!((w.elapsed_s(2 * S) - 2.0).abs() < 1e-12);
    }
}
