//! Real time: which command of each robot the plant applies at a tick.

use tandem_messages::protocol::newest_common_tick;
use tandem_messages::{Command, MAX_ROBOTS};

/// Commands kept per robot, by tick (a ring over the last few ticks).
pub const KEEP: usize = 8;

/// What the plant does with the arms at a tick while the object is held.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Together {
    /// Every arm moves on its command of this tick.
    Move(u64),
    /// Every arm is held: no tick has every arm's command, or one of them is a hold.
    Hold,
}

/// The last few commands of each robot, by tick: while the object is held every arm's
/// command must come from the same state tick, or the arms pull the object apart.
/// Fixed size: recording and choosing never allocate.
#[derive(Clone, Debug)]
pub struct RecentCommands {
    recent: [[Option<Command>; KEEP]; MAX_ROBOTS],
}

impl Default for RecentCommands {
    fn default() -> Self {
        Self {
            recent: [[None; KEEP]; MAX_ROBOTS],
        }
    }
}

impl RecentCommands {
    /// Keeps `c` in its robot's slot for its tick (replacing the one [`KEEP`] ticks
    /// older). A robot index out of range is ignored.
    pub fn record(&mut self, c: &Command) {
        if let Some(r) = self.recent.get_mut(c.robot as usize) {
            r[(c.header.tick % KEEP as u64) as usize] = Some(*c);
        }
    }

    /// Robot `r`'s command of exactly tick `t`.
    fn of(&self, r: usize, t: u64) -> Option<&Command> {
        self.recent[r][(t % KEEP as u64) as usize]
            .as_ref()
            .filter(|c| c.header.tick == t)
    }

    /// The oldest tick still fresh at `k` (within `stale_ticks` and the ring).
    fn oldest_fresh(k: u64, stale_ticks: u64) -> u64 {
        k.saturating_sub(stale_ticks.min(KEEP as u64 - 1))
    }

    /// Fills `out` (one slot per robot) with the commands to apply at tick `k`: each
    /// robot's newest fresh one (from tick `k - stale_ticks` to `k`), or `None` to hold it.
    pub fn choose(&self, k: u64, stale_ticks: u64, out: &mut [Option<Command>]) {
        let oldest = Self::oldest_fresh(k, stale_ticks);
        for (r, slot) in out.iter_mut().enumerate().take(MAX_ROBOTS) {
            let t = newest_common_tick(oldest, k, |t| self.of(r, t).is_some());
            *slot = t.and_then(|t| self.of(r, t)).copied();
        }
    }

    /// While the object is held: fills `out` with every arm's command of the newest fresh
    /// tick at which all of them are in, or `None` for all (and says which): also when an
    /// arm sent a hold at that tick or since.
    pub fn choose_together(
        &self,
        k: u64,
        stale_ticks: u64,
        out: &mut [Option<Command>],
    ) -> Together {
        let arms = out.len().min(MAX_ROBOTS);
        let oldest = Self::oldest_fresh(k, stale_ticks);
        let all_in = |t| (0..arms).all(|r| self.of(r, t).is_some());
        let no_hold_since =
            |t: u64| (0..arms).all(|r| (t..=k).all(|u| self.of(r, u).is_none_or(|c| c.hold == 0)));
        // An arm's hold at or after the common tick: it gave up on cooperating there.
        let tick = newest_common_tick(oldest, k, all_in).filter(|&t| no_hold_since(t));
        for (r, slot) in out.iter_mut().enumerate().take(arms) {
            *slot = tick.and_then(|t| self.of(r, t)).copied();
        }
        tick.map_or(Together::Hold, Together::Move)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_testkit::command;

    fn hold(robot: u32, tick: u64) -> Command {
        Command {
            hold: 1,
            ..command(robot, tick, 0.0)
        }
    }

    fn ticks(out: &[Option<Command>]) -> Vec<Option<u64>> {
        out.iter().map(|c| c.map(|c| c.header.tick)).collect()
    }

    #[test]
    fn each_free_robot_gets_its_newest_fresh_command() {
        let mut recent = RecentCommands::default();
        for (r, t) in [(0, 7), (0, 9), (0, 8), (1, 4)] {
            recent.record(&command(r, t, t as f64));
        }
        recent.record(&command(0, 11, 11.0)); // from the future: not yet
        let mut out = [None; 2];
        recent.choose(10, 3, &mut out);
        assert_eq!(ticks(&out), [Some(9), None], "robot 1's tick 4 is stale");
        assert_eq!(out[0].unwrap().qdot[0], 9.0);
        recent.choose(10, 6, &mut out);
        assert_eq!(ticks(&out), [Some(9), Some(4)]);
    }

    #[test]
    fn while_held_the_arms_move_on_the_newest_tick_they_all_have() {
        let mut recent = RecentCommands::default();
        for (r, t) in [(0, 8), (1, 8), (0, 9), (0, 10), (1, 10)] {
            recent.record(&command(r, t, t as f64));
        }
        let mut out = [None; 2];
        assert_eq!(recent.choose_together(10, 3, &mut out), Together::Move(10));
        assert_eq!(ticks(&out), [Some(10), Some(10)]);
        // Arm 1 a tick behind: both move on tick 10 again, never 11 with 10.
        recent.record(&command(0, 11, 11.0));
        assert_eq!(recent.choose_together(11, 3, &mut out), Together::Move(10));
        assert_eq!(ticks(&out), [Some(10), Some(10)]);
        assert_eq!(out[0].unwrap().qdot[0], 10.0);
    }

    #[test]
    fn while_held_arms_a_tick_apart_never_move_on_different_ticks() {
        let mut recent = RecentCommands::default();
        recent.record(&command(0, 10, 1.0));
        recent.record(&command(1, 9, 1.0));
        let mut out = [None; 2];
        assert_eq!(recent.choose_together(10, 3, &mut out), Together::Hold);
        assert_eq!(ticks(&out), [None, None], "9 and 10 never pair");
        recent.choose(10, 3, &mut out);
        assert_eq!(ticks(&out), [Some(10), Some(9)], "free arms move alone");
    }

    #[test]
    fn while_held_a_missing_arm_or_a_stale_pair_holds_every_arm() {
        let mut recent = RecentCommands::default();
        recent.record(&command(0, 10, 1.0));
        let mut out = [None; 2];
        assert_eq!(recent.choose_together(10, 3, &mut out), Together::Hold);
        recent.record(&command(1, 10, 1.0));
        assert_eq!(recent.choose_together(13, 3, &mut out), Together::Move(10));
        assert_eq!(
            recent.choose_together(14, 3, &mut out),
            Together::Hold,
            "stale"
        );
        assert_eq!(ticks(&out), [None, None]);
    }

    #[test]
    fn while_held_one_arms_hold_holds_every_arm_at_that_tick() {
        let mut recent = RecentCommands::default();
        recent.record(&command(0, 9, 1.0));
        recent.record(&command(1, 9, 1.0));
        recent.record(&hold(0, 10));
        recent.record(&command(1, 10, 1.0));
        let mut out = [None; 2];
        assert_eq!(
            recent.choose_together(10, 3, &mut out),
            Together::Hold,
            "not the older pair of 9 either: 10 is newer"
        );
        assert_eq!(ticks(&out), [None, None]);
    }

    #[test]
    fn while_held_a_hold_newer_than_the_common_tick_holds_every_arm() {
        let mut recent = RecentCommands::default();
        recent.record(&command(0, 9, 1.0));
        recent.record(&command(1, 9, 1.0));
        let mut out = [None; 2];
        assert_eq!(recent.choose_together(10, 3, &mut out), Together::Move(9));
        // Arm 0 stopped; arm 1 gave up waiting for the pair of 10.
        recent.record(&hold(1, 10));
        assert_eq!(recent.choose_together(11, 3, &mut out), Together::Hold);
    }

    #[test]
    fn a_stale_limit_beyond_the_ring_stops_at_the_ring() {
        let mut recent = RecentCommands::default();
        recent.record(&command(0, 1, 1.0));
        let mut out = [None; 1];
        recent.choose(1 + KEEP as u64, 100, &mut out);
        assert_eq!(
            ticks(&out),
            [None],
            "overwritten or not, it is past the ring"
        );
    }

    #[test]
    fn an_unknown_robot_is_ignored() {
        let mut recent = RecentCommands::default();
        recent.record(&command(MAX_ROBOTS as u32, 1, 1.0));
        let mut out = [None; MAX_ROBOTS];
        recent.choose(1, 3, &mut out);
        assert!(out.iter().all(Option::is_none));
    }
}
