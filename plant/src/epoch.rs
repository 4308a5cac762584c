//! The epoch gate: a restarted controller's predecessor may still have commands in flight.

use tandem_messages::protocol::NewestEpoch;
use tandem_messages::{Command, MAX_ROBOTS};

/// Keeps, per robot, the newest sender epoch seen: a command from an earlier epoch (a
/// controller that has been restarted since) is refused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EpochGate {
    epochs: [NewestEpoch; MAX_ROBOTS],
}

impl EpochGate {
    /// Whether `c` comes from its robot's current epoch (the newest seen, which it may
    /// itself start). A robot index out of range is refused.
    pub fn admit(&mut self, c: &Command) -> bool {
        self.epochs
            .get_mut(c.robot as usize)
            .is_some_and(|e| e.admits(c.header.epoch))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_testkit::WithHeader;

    /// A command of `robot` (tick 0, at rest) sent in `epoch`.
    fn command(robot: u32, epoch: u64) -> Command {
        tandem_testkit::command(robot, 0, 0.0).with_epoch(epoch)
    }

    #[test]
    fn a_command_of_an_earlier_epoch_of_its_robot_is_refused() {
        let mut gate = EpochGate::default();
        assert!(gate.admit(&command(0, 3)));
        assert!(gate.admit(&command(0, 3)), "the same epoch goes on");
        assert!(!gate.admit(&command(0, 2)), "the dead predecessor");
        assert!(gate.admit(&command(0, 4)), "a newer restart");
        assert!(!gate.admit(&command(0, 3)));
    }

    #[test]
    fn robots_have_their_own_epochs_and_an_unknown_robot_is_refused() {
        let mut gate = EpochGate::default();
        assert!(gate.admit(&command(0, 5)));
        assert!(gate.admit(&command(1, 1)), "robot 1 is not behind robot 0");
        assert!(!gate.admit(&command(MAX_ROBOTS as u32, 9)));
    }
}
