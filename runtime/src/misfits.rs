//! Messages whose indexes do not fit the run, or whose tick or epoch cannot be right
//! ([`tandem_messages::fit`]): dropped before the process sees them, and reported once per
//! topic as a fault event of the process that got them, so that garbage on every tick
//! costs no allocation and floods no log.

use tandem_messages::topics::{Msg, TopicId};
use tandem_messages::{header_fits, Misfit, ProcessEvent, Role, Sizes};

/// What becomes of one message.
#[derive(Debug, PartialEq)]
pub enum Verdict {
    /// It fits: deliver it.
    Fits,
    /// It does not, and was reported before: drop it.
    Drop,
    /// It does not, for the first time on its topic: drop it, send this fault event
    /// (boxed: the verdict of every message stays small).
    Report(Box<ProcessEvent>),
}

/// The misfits one process got, by topic.
#[derive(Debug)]
pub struct Misfits {
    sizes: Sizes,
    reported: [bool; TopicId::ALL.len()],
}

impl Misfits {
    /// Judges messages against a run of `sizes`.
    pub fn new(sizes: Sizes) -> Self {
        Self {
            sizes,
            reported: [false; TopicId::ALL.len()],
        }
    }

    /// Whether `msg`, received at `now_ns` of the wall clock, fits (nothing is reported).
    pub fn fits(&self, msg: Msg<'_>, now_ns: u64) -> bool {
        self.check(msg, now_ns).is_ok()
    }

    fn check(&self, msg: Msg<'_>, now_ns: u64) -> Result<(), Misfit> {
        msg.fits(&self.sizes)?;
        header_fits(msg.header(), &self.sizes, now_ns)
    }

    /// What becomes of `msg`, received by `role` at `now_ns` of the wall clock.
    pub fn judge(&mut self, role: &Role, msg: Msg<'_>, now_ns: u64) -> Verdict {
        let Err(misfit) = self.check(msg, now_ns) else {
            return Verdict::Fits;
        };
        let topic = msg.topic();
        if std::mem::replace(&mut self.reported[topic as usize], true) {
            return Verdict::Drop;
        }
        let text = format!(
            "dropped {} messages that do not fit the run ({misfit}), from this one on",
            topic.name()
        );
        eprintln!("[{role}] {text}");
        Verdict::Report(Box::new(ProcessEvent::fault(
            &role.to_string(),
            msg.header().tick,
            &text,
        )))
    }
}

#[cfg(test)]
mod tests {
    use tandem_messages::topics::COMMAND;
    use tandem_messages::Command;

    use super::*;

    const RUN: Sizes = Sizes {
        robots: 2,
        controllers: 2,
        actions: 3,
        tasks: 10,
        ticks: 100,
    };

    #[test]
    fn a_misfit_is_reported_once_per_topic_and_dropped_every_time() {
        let mut m = Misfits::new(RUN);
        let role = Role::Plant;
        let good = Command::default();
        let bad = Command {
            robot: 2,
            ..Command::default()
        };
        let now = tandem_bus::wall_ns();
        assert_eq!(m.judge(&role, COMMAND.msg(&good), now), Verdict::Fits);
        let Verdict::Report(e) = m.judge(&role, COMMAND.msg(&bad), now) else {
            panic!("the first misfit is reported");
        };
        assert!(
            e.text().contains("robot is 2, the run has 2"),
            "{}",
            e.text()
        );
        assert_eq!(m.judge(&role, COMMAND.msg(&bad), now), Verdict::Drop);
        assert_eq!(m.judge(&role, COMMAND.msg(&good), now), Verdict::Fits);
    }

    #[test]
    fn a_forged_epoch_or_tick_is_dropped_and_a_restarted_senders_is_not() {
        let mut m = Misfits::new(RUN);
        let now = tandem_bus::wall_ns();
        let mut c = Command::default();
        c.header.epoch = now;
        assert_eq!(m.judge(&Role::Plant, COMMAND.msg(&c), now), Verdict::Fits);
        // A controller started again, a few seconds later: its epoch is newer.
        c.header.epoch = now + 3_000_000_000;
        assert_eq!(
            m.judge(&Role::Plant, COMMAND.msg(&c), now + 3_000_000_100),
            Verdict::Fits
        );
        c.header.epoch = u64::MAX;
        let Verdict::Report(e) = m.judge(&Role::Plant, COMMAND.msg(&c), now) else {
            panic!("a forged epoch is reported");
        };
        assert!(
            e.text().contains("epoch is 18446744073709551615"),
            "{}",
            e.text()
        );
        c.header.epoch = now;
        c.header.tick = 101;
        assert_eq!(m.judge(&Role::Plant, COMMAND.msg(&c), now), Verdict::Drop);
        assert!(!m.fits(COMMAND.msg(&c), now));
    }
}
