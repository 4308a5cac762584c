//! Limits every service is opened with. Opening values are minimum requirements in
//! iceoryx2, and a service must be created with the largest; one set for all keeps that true.

use tandem_messages::Role;

/// How many ports and nodes the run's services are created with. iceoryx2 takes a value
/// given at opening as a minimum: every process and every client opens with [`Limits::FLOOR`]
/// (docs/ABI.md) and the supervisor creates the services with the run's own, which are
/// never below it, so that one set is the largest, as iceoryx2 needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Publishers per topic.
    pub publishers: usize,
    /// Subscribers per topic.
    pub subscribers: usize,
    /// Nodes in a run.
    pub nodes: usize,
    /// Notifiers per wake service.
    pub notifiers: usize,
}

/// Ports and nodes a restart needs beside the ones it replaces: a restarted process
/// briefly overlaps with its dead predecessor until cleanup, and faults may restart
/// several processes at once.
pub const RESTART_ROOM: usize = 2;
/// Observers (`tandem top`, `record`, `view`, third-party readers) a run makes room for
/// unless told otherwise (`tandem launch --observers`): two recorders and a `top`, as
/// before the limits came from the run. Each one more costs about 1.3 MB of shared memory
/// per plant-state publisher (130 samples of 9,600 B), locked into every real-time
/// process that maps it (docs/BENCHMARKS.md).
pub const OBSERVERS: usize = 3;

impl Limits {
    /// What every opener asks for, and the least any run is created with: enough for
    /// the two-arm missions with two observers.
    pub const FLOOR: Limits = Limits {
        publishers: 8,
        subscribers: 8,
        nodes: 32,
        notifiers: 32,
    };

    /// The limits of a run whose busiest topic has `publishers` publishers and `readers`
    /// readers (its supervisor and bridge included), of `processes` processes in all,
    /// with room for `observers` observers and for restarts.
    pub fn of(publishers: usize, readers: usize, processes: usize, observers: usize) -> Self {
        let f = Self::FLOOR;
        Self {
            publishers: f.publishers.max(publishers + RESTART_ROOM),
            subscribers: f.subscribers.max(readers + observers + RESTART_ROOM),
            nodes: f.nodes.max(processes + observers + RESTART_ROOM),
            // A wake service's notifiers: at most one per process of the run.
            notifiers: f.notifiers.max(processes + RESTART_ROOM),
        }
    }
}

/// Listeners per wake service: its one process (and a predecessor not yet cleaned up).
pub const MAX_LISTENERS: usize = 4;
/// Samples a subscriber may hold unread: 128 ticks at 1 kHz.
pub const BUFFER: usize = 128;
/// A late or restarted subscriber gets the last two samples of each publisher: a
/// restarted lockstep plant needs the phase of its tick, sent before the next one.
pub const HISTORY: usize = 2;
/// What the run's logger alone gets: this many samples unread, and as history when it
/// (re)starts, so that a restarted logger records what its predecessor had not flushed
/// and what was sent while none ran. 1,024 ticks: a kill ([`LOGGER_HANG`] for a hang,
/// a restart, and the unflushed part) is about half of it at 1 kHz.
pub const RECORD_DEPTH: usize = 1024;
/// Loggers with a deep buffer on one service at once: the live one and a dead
/// predecessor the supervisor has not cleaned up yet. Publishers preallocate for them
/// only ([`preallocated`]), not for every subscriber.
pub const DEEP_SUBSCRIBERS: usize = 2;
/// The supervisor kills a silent logger after this (or the mission's hang timeout if
/// shorter): a stopped logger's loss is covered by [`RECORD_DEPTH`] only while the
/// stop, the restart and the unflushed part fit in it.
pub const LOGGER_HANG: std::time::Duration = std::time::Duration::from_millis(250);
/// A subscriber's buffer and the history it asks for when it connects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Depth {
    /// Samples it may hold unread.
    pub buffer: usize,
    /// Samples of each publisher's past it gets when it connects.
    pub history: usize,
}

impl Depth {
    /// The run's logger records everything, across its own restarts: it gets
    /// [`RECORD_DEPTH`]. Everyone else the last [`HISTORY`] samples: a
    /// restarted controller or coordinator acts on the present, never on old ticks.
    pub fn of(role: &Role) -> Self {
        match role {
            Role::Logger => Depth {
                buffer: RECORD_DEPTH,
                history: RECORD_DEPTH,
            },
            _ => Depth {
                buffer: BUFFER,
                history: HISTORY,
            },
        }
    }
}

/// Samples a publisher preallocates, given iceoryx2's worst case (each of the service's
/// `subscribers` with the deepest buffer): only [`DEEP_SUBSCRIBERS`] buffers are deep, the
/// others hold at most [`BUFFER`]. A quarter of the worst case's shared memory with 8.
pub fn preallocated(worst_case: usize, subscribers: usize) -> usize {
    let shallow = subscribers.saturating_sub(DEEP_SUBSCRIBERS);
    worst_case.saturating_sub(shallow * (RECORD_DEPTH - BUFFER))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_runs_logger_subscribes_deep() {
        assert_eq!(Depth::of(&Role::Logger).history, RECORD_DEPTH);
        assert_eq!(Depth::of(&Role::Logger).buffer, RECORD_DEPTH);
        for role in [
            Role::Plant,
            Role::controller("left"),
            Role::Coordinator,
            Role::Supervisor,
            Role::observer("record"),
        ] {
            let d = Depth::of(&role);
            assert_eq!((d.buffer, d.history), (BUFFER, HISTORY), "{role}");
        }
    }

    #[test]
    fn publishers_preallocate_for_two_deep_buffers_and_shallow_others() {
        // iceoryx2's worst case: every subscriber's buffer and borrowed samples, the
        // history, the publisher's loans.
        let (borrowed, loans) = (2, 2);
        let subscribers = Limits::FLOOR.subscribers;
        let worst = subscribers * (RECORD_DEPTH + borrowed) + RECORD_DEPTH + loans;
        let shallow = subscribers - DEEP_SUBSCRIBERS;
        assert_eq!(
            preallocated(worst, subscribers),
            shallow * (BUFFER + borrowed)
                + DEEP_SUBSCRIBERS * (RECORD_DEPTH + borrowed)
                + RECORD_DEPTH
                + loans
        );
        assert!(preallocated(worst, subscribers) * 2 < worst);
    }

    #[test]
    fn a_run_gets_its_own_counts_and_never_less_than_the_floor() {
        // Two arms: the state read by 6, with 3 observers; the rest at the floor.
        let two = Limits::of(3, 6, 6, OBSERVERS);
        assert_eq!(
            two,
            Limits {
                subscribers: 6 + OBSERVERS + RESTART_ROOM,
                ..Limits::FLOOR
            }
        );
        // Sixteen arms with 8 observers: events from 21 processes, the state read by 16
        // controllers, the logger, the supervisor and the bridge; 30 processes.
        let big = Limits::of(21, 19, 30, 8);
        assert_eq!(big.publishers, 21 + RESTART_ROOM);
        assert_eq!(big.subscribers, 19 + 8 + RESTART_ROOM);
        assert_eq!(big.nodes, 30 + 8 + RESTART_ROOM);
        assert_eq!(big.notifiers, 30 + RESTART_ROOM);
        assert_eq!(Limits::of(0, 0, 0, 0), Limits::FLOOR);
    }

    #[test]
    fn the_record_depth_covers_a_logger_hang_its_restart_and_its_unflushed_part() {
        // At 1 kHz; the restart (backoff, start, connect) measured at about 0.15 s, the
        // unflushed part at most 0.1 s, a heartbeat's lateness 0.1 s.
        let ticks = |s: f64| (s * 1000.0) as usize;
        let window = ticks(LOGGER_HANG.as_secs_f64() + 0.1 + 0.15 + 0.1);
        assert!(window * 3 / 2 <= RECORD_DEPTH, "{window}");
    }
}
