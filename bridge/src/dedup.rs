//! Dropping what was delivered already: a sample is identified by its topic, its sender's
//! epoch (changes at every start of the sender) and its sequence number (per topic, counts
//! up from 0 in each epoch). Samples come again when a peer bridge sends its recent ones
//! on (re)connection, or a restarted bridge reads the history of a local publisher.

use tandem_bus::TopicId;

/// Senders remembered (each process of a run publishes once per life and topic): every
/// topic of every controller of the largest run, with room for restarts.
const SENDERS: usize = 8 * tandem_messages::MAX_ROBOTS;

/// The newest sequence number delivered per (topic, sender epoch).
#[derive(Clone, Debug)]
pub struct Dedup {
    seen: [Option<(TopicId, u64, u64)>; SENDERS],
    next: usize,
}

impl Default for Dedup {
    fn default() -> Self {
        Self {
            seen: [None; SENDERS],
            next: 0,
        }
    }
}

impl Dedup {
    /// Whether the sample (`topic`, `epoch`, `seq`) is new, i.e. newer than every one of
    /// its sender delivered so far; if so it counts as delivered.
    pub fn fresh(&mut self, topic: TopicId, epoch: u64, seq: u64) -> bool {
        let slot = self
            .seen
            .iter_mut()
            .flatten()
            .find(|(t, e, _)| *t == topic && *e == epoch);
        match slot {
            Some((_, _, last)) if seq <= *last => false,
            Some((_, _, last)) => {
                *last = seq;
                true
            }
            None => {
                // A new sender: the oldest slot made goes (senders come and go in order).
                self.seen[self.next] = Some((topic, epoch, seq));
                self.next = (self.next + 1) % SENDERS;
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_sample_is_delivered_once_in_order_per_sender() {
        let mut d = Dedup::default();
        assert!(d.fresh(TopicId::State, 1, 0));
        assert!(d.fresh(TopicId::State, 1, 1));
        assert!(!d.fresh(TopicId::State, 1, 1), "again");
        assert!(!d.fresh(TopicId::State, 1, 0), "older");
        assert!(d.fresh(TopicId::State, 1, 5), "a gap is no duplicate");
        // Another topic, another epoch (a restarted sender starts at 0 again).
        assert!(d.fresh(TopicId::Phase, 1, 0));
        assert!(d.fresh(TopicId::State, 2, 0));
        assert!(!d.fresh(TopicId::State, 2, 0));
    }

    #[test]
    fn old_senders_are_forgotten_first() {
        let mut d = Dedup::default();
        for epoch in 0..=SENDERS as u64 {
            assert!(d.fresh(TopicId::Command, epoch, 3));
        }
        // Sender 0 was forgotten (its slot taken), the newest are remembered.
        assert!(d.fresh(TopicId::Command, 0, 3));
        assert!(!d.fresh(TopicId::Command, SENDERS as u64, 3));
    }
}
