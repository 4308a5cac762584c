//! Limits every service is opened with. Opening values are minimum requirements in
//! iceoryx2, and a service must be created with the largest; one set for all keeps that true.

use tandem_messages::Role;

/// Publishers per topic (several controllers publish commands; a restarted process
/// briefly overlaps with its dead predecessor until cleanup).
pub const MAX_PUBLISHERS: usize = 8;
/// Subscribers per topic (the state has the most: controllers, logger, supervisor).
pub const MAX_SUBSCRIBERS: usize = 8;
/// Nodes in a run: every process, with room for restarted ones and observers.
pub const MAX_NODES: usize = 32;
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
/// Notifiers per wake service: every publisher that wakes the process, with room for
/// restarts.
pub const MAX_NOTIFIERS: usize = 32;
/// Listeners per wake service: its one process (and a predecessor not yet cleaned up).
pub const MAX_LISTENERS: usize = 4;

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

/// Samples a publisher preallocates, given iceoryx2's worst case (every subscriber with the
/// deepest buffer): only [`DEEP_SUBSCRIBERS`] buffers are deep, the others hold at
/// most [`BUFFER`]. A quarter of the worst case's shared memory.
pub fn preallocated(worst_case: usize) -> usize {
    let shallow = MAX_SUBSCRIBERS - DEEP_SUBSCRIBERS;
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
        let worst = MAX_SUBSCRIBERS * (RECORD_DEPTH + borrowed) + RECORD_DEPTH + loans;
        let shallow = MAX_SUBSCRIBERS - DEEP_SUBSCRIBERS;
        assert_eq!(
            preallocated(worst),
            shallow * (BUFFER + borrowed)
                + DEEP_SUBSCRIBERS * (RECORD_DEPTH + borrowed)
                + RECORD_DEPTH
                + loans
        );
        assert!(preallocated(worst) * 2 < worst);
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
