//! In-memory ports: a process's decisions tested without iceoryx2.

use std::time::Duration;

pub use tandem_messages::topics::Owned;
use tandem_messages::topics::{Topic, TopicId, COMMAND, EVENTS};
use tandem_messages::{Command, Payload, ProcessEvent};

use crate::node::{Io, IoError, Msg};

/// Ports in memory: what a process sends is kept in order, the clock is set by the test.
#[derive(Debug, Default)]
pub struct MemoryIo {
    /// Everything sent, oldest first, headers stamped as the bus would (seq per topic,
    /// epoch, clock).
    pub sent: Vec<Owned>,
    /// Topics refreshed, oldest first.
    pub refreshed: Vec<TopicId>,
    /// The clock (ns).
    pub now_ns: u64,
    /// The epoch stamped into what is sent.
    pub epoch: u64,
    /// What [`Io::newest`] finds (the last of each topic).
    pub newest: Vec<Owned>,
    /// Inputs closed by [`Io::close_input`].
    pub closed: Vec<TopicId>,
    seq: Vec<(TopicId, u64)>,
}

impl MemoryIo {
    /// Ports whose clock starts at `now_ns`.
    pub fn at(now_ns: u64) -> Self {
        Self {
            now_ns,
            epoch: 1,
            ..Self::default()
        }
    }

    /// Takes what was sent since the last call.
    pub fn take(&mut self) -> Vec<Owned> {
        std::mem::take(&mut self.sent)
    }

    /// The commands among `sent`.
    pub fn commands(&self) -> Vec<Command> {
        self.sent
            .iter()
            .filter_map(|m| m.payload(COMMAND).copied())
            .collect()
    }

    /// The events among `sent`.
    pub fn events(&self) -> Vec<ProcessEvent> {
        self.sent
            .iter()
            .filter_map(|m| m.payload(EVENTS).copied())
            .collect()
    }

    /// Offers `value` on `topic` to [`Io::newest`] (what a restarted process finds).
    pub fn offer<T: Payload>(&mut self, topic: Topic<T>, value: T) {
        self.newest.push(Owned::of(topic.msg(&value)));
    }

    /// Advances the clock by `d`.
    pub fn advance(&mut self, d: Duration) {
        self.now_ns += d.as_nanos() as u64;
    }
}

impl Io for MemoryIo {
    fn send(&mut self, msg: Msg<'_>) -> Result<(), IoError> {
        let topic = msg.topic();
        let seq = match self.seq.iter_mut().find(|(t, _)| *t == topic) {
            Some((_, n)) => {
                *n += 1;
                *n - 1
            }
            None => {
                self.seq.push((topic, 1));
                0
            }
        };
        let mut owned = Owned::of(msg);
        let h = owned.header_mut();
        h.seq = seq;
        h.epoch = self.epoch;
        h.stamp_ns = self.now_ns;
        self.sent.push(owned);
        Ok(())
    }

    fn refresh(&mut self, topic: TopicId) -> Result<(), IoError> {
        self.refreshed.push(topic);
        Ok(())
    }

    fn now_ns(&self) -> u64 {
        self.now_ns
    }

    fn newest(&mut self, topic: TopicId, _patience: Duration) -> Result<Option<Owned>, IoError> {
        Ok(self
            .newest
            .iter()
            .rev()
            .find(|m| m.topic() == topic)
            .copied())
    }

    fn close_input(&mut self, topic: TopicId) -> Result<(), IoError> {
        self.closed.push(topic);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::PlantState;

    #[test]
    fn sent_messages_are_stamped_like_the_bus_does() {
        let mut io = MemoryIo::at(5);
        let c = Command::default();
        io.send(Msg::Command(&c)).unwrap();
        io.send(Msg::Command(&c)).unwrap();
        io.send(Msg::State(&PlantState::default())).unwrap();
        let seqs: Vec<u64> = io.sent.iter_mut().map(|m| m.header_mut().seq).collect();
        assert_eq!(seqs, [0, 1, 0]);
        assert_eq!(io.commands().len(), 2);
        assert!(io
            .commands()
            .iter()
            .all(|c| c.header.stamp_ns == 5 && c.header.epoch == 1));
    }
}
