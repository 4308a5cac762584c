//! The tick protocol: the one definition of each of its constants and rules, for every
//! process and tool.
//!
//! Real time, one period of a cooperative tick `k` (docs/PROTOCOL.md, "One period"):
//! the plant publishes state `k` at its deadline; each arm's controller answers it with
//! its request of tick `k`; the coordinator answers only the pair of requests of one tick
//! (never two ticks' requests together); each controller takes only the answer of its own
//! tick and sends its command of tick `k`; at the next deadline the plant applies the
//! newest tick for which every arm's command is in ([`newest_common_tick`]), and holds
//! every arm if there is none or one of them is a hold. So the arms never move on
//! commands computed from different states.

use std::time::Duration;

use serde::{Deserialize, Serialize};

/// The stages of one real-time period, in order: each ends where the next begins.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The plant's deadline to its wake-up (its lateness: the scheduler's part).
    Wake,
    /// The plant's wake-up to its publish of the state: its step of the world (with
    /// MuJoCo, `mj_step`) and the publish.
    Step,
    /// The state's publish to the controller's request (its wake-up and first pass); for a
    /// tick without cooperation, to its command (the whole pass).
    FirstPass,
    /// The request's send to the coordinator having every arm's request of the tick.
    Request,
    /// The pair to the coordinator's answer.
    Coordinator,
    /// The answer to the controller's command (its wake-up and second pass).
    SecondPass,
    /// The command's send to the plant's step that applies it (the slack of the period).
    Command,
}

/// The number of [`Stage`]s.
pub const STAGES: usize = 7;

impl Stage {
    /// Every stage, in order.
    pub const ALL: [Stage; STAGES] = [
        Stage::Wake,
        Stage::Step,
        Stage::FirstPass,
        Stage::Request,
        Stage::Coordinator,
        Stage::SecondPass,
        Stage::Command,
    ];

    /// The stage's name (as in summaries and figures).
    pub const fn name(self) -> &'static str {
        match self {
            Stage::Wake => "wake",
            Stage::Step => "step",
            Stage::FirstPass => "first_pass",
            Stage::Request => "request",
            Stage::Coordinator => "coordinator",
            Stage::SecondPass => "second_pass",
            Stage::Command => "command",
        }
    }
}

/// The newest tick from `oldest` to `newest` (counting down) for which `has(tick)` holds:
/// the rule by which the plant (every arm's command of a tick) and the coordinator (every
/// arm's request of a tick) find the tick to act on. Ticks pair only when equal.
pub fn newest_common_tick(oldest: u64, newest: u64, has: impl Fn(u64) -> bool) -> Option<u64> {
    (oldest..=newest).rev().find(|&t| has(t))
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
    fn the_newest_common_tick_counts_down_and_pairs_only_equal_ticks() {
        let have = [7u64, 9];
        assert_eq!(newest_common_tick(5, 10, |t| have.contains(&t)), Some(9));
        assert_eq!(newest_common_tick(5, 8, |t| have.contains(&t)), Some(7));
        assert_eq!(newest_common_tick(8, 8, |t| have.contains(&t)), None);
        assert_eq!(newest_common_tick(10, 5, |_| true), None, "an empty range");
    }

    #[test]
    fn stages_are_in_order_and_named_once() {
        let names: Vec<_> = Stage::ALL.iter().map(|s| s.name()).collect();
        assert_eq!(names.len(), STAGES);
        assert_eq!(names[..2], ["wake", "step"]);
        assert_eq!(names[STAGES - 1], "command");
        let unique: std::collections::BTreeSet<_> = names.iter().collect();
        assert_eq!(unique.len(), STAGES, "{names:?}");
        // `Stage as usize` indexes the arrays: the order of ALL is the declaration order.
        assert!(Stage::ALL.iter().enumerate().all(|(i, s)| *s as usize == i));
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
