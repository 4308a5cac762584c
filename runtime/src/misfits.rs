//! Messages whose indexes do not fit the run ([`tandem_messages::fit`]): dropped before
//! the process sees them, and reported once per topic as a fault event of the process
//! that got them, so that garbage on every tick costs no allocation and floods no log.

use tandem_messages::topics::{Msg, TopicId};
use tandem_messages::{ProcessEvent, Role, Sizes};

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

    /// Whether `msg` fits (nothing is reported).
    pub fn fits(&self, msg: Msg<'_>) -> bool {
        msg.fits(&self.sizes).is_ok()
    }

    /// What becomes of `msg`, received by `role`.
    pub fn judge(&mut self, role: &Role, msg: Msg<'_>) -> Verdict {
        let Err(misfit) = msg.fits(&self.sizes) else {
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

    #[test]
    fn a_misfit_is_reported_once_per_topic_and_dropped_every_time() {
        let run = Sizes {
            robots: 2,
            controllers: 2,
            actions: 3,
            tasks: 10,
        };
        let mut m = Misfits::new(run);
        let role = Role::Plant;
        let good = Command::default();
        let bad = Command {
            robot: 2,
            ..Command::default()
        };
        assert_eq!(m.judge(&role, COMMAND.msg(&good)), Verdict::Fits);
        let Verdict::Report(e) = m.judge(&role, COMMAND.msg(&bad)) else {
            panic!("the first misfit is reported");
        };
        assert!(
            e.text().contains("robot is 2, the run has 2"),
            "{}",
            e.text()
        );
        assert_eq!(m.judge(&role, COMMAND.msg(&bad)), Verdict::Drop);
        assert_eq!(m.judge(&role, COMMAND.msg(&good)), Verdict::Fits);
    }
}
