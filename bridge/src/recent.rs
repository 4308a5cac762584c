//! The last samples sent on each outgoing topic, to send again when a peer bridge
//! (re)appears: what it missed while it was down, or the link was, is what its
//! consumers wait for (the lockstep protocol then waits on exactly those). Receivers drop
//! what they had already ([`crate::Dedup`]). Buffers are reused: no allocation once full.

use tandem_bus::TopicId;

/// Samples kept per topic: the newest two per sender, as the bus's own history, for as
/// many senders as a host may have on one topic (a controller per robot).
pub const KEPT: usize = 2 * tandem_messages::MAX_ROBOTS;

/// One topic's ring of recent samples.
#[derive(Clone, Debug, Default)]
struct Ring {
    topic: Option<TopicId>,
    samples: [Vec<u8>; KEPT],
    /// Samples kept (at most [`KEPT`]) and the slot the next goes to.
    len: usize,
    next: usize,
}

/// The recent samples of every outgoing topic.
#[derive(Clone, Debug, Default)]
pub struct Recent {
    rings: Vec<Ring>,
}

impl Recent {
    /// Keeps the bytes of a sample just sent on `topic`.
    pub fn keep(&mut self, topic: TopicId, bytes: &[u8]) {
        let i = match self.rings.iter().position(|r| r.topic == Some(topic)) {
            Some(i) => i,
            None => {
                self.rings.push(Ring {
                    topic: Some(topic),
                    ..Ring::default()
                });
                self.rings.len() - 1
            }
        };
        let r = &mut self.rings[i];
        let slot = &mut r.samples[r.next];
        slot.clear();
        slot.extend_from_slice(bytes);
        r.next = (r.next + 1) % KEPT;
        r.len = (r.len + 1).min(KEPT);
    }

    /// Every kept sample, oldest first per topic, topics in the order first kept.
    pub fn each(&self, mut f: impl FnMut(TopicId, &[u8])) {
        for r in &self.rings {
            let Some(topic) = r.topic else { continue };
            let first = (r.next + KEPT - r.len) % KEPT;
            for k in 0..r.len {
                f(topic, &r.samples[(first + k) % KEPT]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(r: &Recent) -> Vec<(TopicId, u8)> {
        let mut v = Vec::new();
        r.each(|t, b| v.push((t, b[0])));
        v
    }

    #[test]
    fn the_newest_samples_of_each_topic_are_kept_oldest_first() {
        let mut r = Recent::default();
        assert!(all(&r).is_empty());
        r.keep(TopicId::Command, &[1]);
        r.keep(TopicId::Status, &[9]);
        r.keep(TopicId::Command, &[2]);
        assert_eq!(
            all(&r),
            [
                (TopicId::Command, 1),
                (TopicId::Command, 2),
                (TopicId::Status, 9)
            ]
        );
        let last = KEPT as u8 + 3;
        for b in 3..=last {
            r.keep(TopicId::Command, &[b]);
        }
        let commands: Vec<u8> = all(&r)
            .into_iter()
            .filter(|(t, _)| *t == TopicId::Command)
            .map(|(_, b)| b)
            .collect();
        let newest: Vec<u8> = (last + 1 - KEPT as u8..=last).collect();
        assert_eq!(commands, newest);
    }
}
