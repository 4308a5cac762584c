//! Real time: which command of each robot the plant applies at a tick.

use tandem_messages::protocol::COMMAND_WINDOW;
use tandem_messages::{Command, MAX_ROBOTS};

/// Commands kept per robot, by tick (a ring over the last few ticks).
pub const KEEP: usize = 8;

/// The last few commands of each robot, by tick: while the object is held every arm's
/// command must come from (nearly) the same tick, or the arms pull the object apart.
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

    /// Fills `out` (one slot per robot) with the commands to apply at tick `k`: each
    /// robot's newest fresh one (from tick `k - stale_ticks` to `k`), or `None` to hold it.
    /// With `together` (the object is held) they are applied only if every robot has one
    /// and their ticks pair within [`COMMAND_WINDOW`]; else every robot is held.
    pub fn choose(&self, k: u64, stale_ticks: u64, together: bool, out: &mut [Option<Command>]) {
        let fresh = |c: &Option<Command>| {
            c.filter(|c| c.header.tick <= k && c.header.tick + stale_ticks >= k)
        };
        for (r, slot) in self.recent.iter().zip(out.iter_mut()) {
            *slot = r.iter().filter_map(fresh).max_by_key(|c| c.header.tick);
        }
        if together {
            let every = out.iter().all(Option::is_some);
            let ticks = out.iter().flatten().map(|c| c.header.tick);
            if !(every && COMMAND_WINDOW.all_pair(ticks)) {
                out.iter_mut().for_each(|c| *c = None);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn command(robot: u32, tick: u64, v: f64) -> Command {
        let mut c = Command {
            robot,
            qdot: [v; 7],
            ..Command::default()
        };
        c.header.tick = tick;
        c
    }

    fn ticks(out: &[Option<Command>]) -> Vec<Option<u64>> {
        out.iter().map(|c| c.map(|c| c.header.tick)).collect()
    }

    #[test]
    fn each_robot_gets_its_newest_fresh_command() {
        let mut recent = RecentCommands::default();
        for (r, t) in [(0, 7), (0, 9), (0, 8), (1, 4)] {
            recent.record(&command(r, t, t as f64));
        }
        recent.record(&command(0, 11, 11.0)); // from the future: not yet
        let mut out = [None; 2];
        recent.choose(10, 3, false, &mut out);
        assert_eq!(ticks(&out), [Some(9), None], "robot 1's tick 4 is stale");
        assert_eq!(out[0].unwrap().qdot[0], 9.0);
        recent.choose(10, 6, false, &mut out);
        assert_eq!(ticks(&out), [Some(9), Some(4)]);
    }

    #[test]
    fn while_held_the_arms_move_only_together() {
        let mut recent = RecentCommands::default();
        recent.record(&command(0, 10, 1.0));
        recent.record(&command(1, 9, 1.0));
        let mut out = [None; 2];
        recent.choose(10, 3, true, &mut out);
        assert_eq!(ticks(&out), [Some(10), Some(9)], "one tick apart pairs");

        let mut recent = RecentCommands::default();
        recent.record(&command(0, 10, 1.0));
        recent.record(&command(1, 8, 1.0));
        recent.choose(10, 3, true, &mut out);
        assert_eq!(ticks(&out), [None, None], "two ticks apart: every arm held");
        recent.choose(10, 3, false, &mut out);
        assert_eq!(ticks(&out), [Some(10), Some(8)], "free arms move alone");
    }

    #[test]
    fn while_held_one_missing_command_holds_every_arm() {
        let mut recent = RecentCommands::default();
        recent.record(&command(0, 10, 1.0));
        let mut out = [None; 2];
        recent.choose(10, 3, true, &mut out);
        assert_eq!(ticks(&out), [None, None]);
    }

    #[test]
    fn an_unknown_robot_is_ignored() {
        let mut recent = RecentCommands::default();
        recent.record(&command(MAX_ROBOTS as u32, 1, 1.0));
        let mut out = [None; MAX_ROBOTS];
        recent.choose(1, 3, false, &mut out);
        assert!(out.iter().all(Option::is_none));
    }
}
