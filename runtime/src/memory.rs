//! In-memory ports: a process's decisions tested without iceoryx2.

use std::time::Duration;

use tandem_bus::TopicId;
use tandem_messages::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, LoggerProgress, MissionPhase, Payload,
    PlantState, PlantTiming, ProcessEvent,
};

use crate::node::{Io, IoError, Msg};

/// An owned copy of a [`Msg`].
// The variants are the payloads themselves (up to a few KiB): boxing them would allocate
// per message, and these copies live only in tests.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Owned {
    State(PlantState),
    Command(Command),
    Request(CoopRequest),
    Velocity(CoopVelocity),
    Phase(MissionPhase),
    Status(ControllerStatus),
    Event(ProcessEvent),
    Restore(PlantState),
    Timing(PlantTiming),
    Progress(LoggerProgress),
}

impl Owned {
    /// A copy of `msg`.
    pub fn of(msg: Msg<'_>) -> Self {
        match msg {
            Msg::State(m) => Owned::State(*m),
            Msg::Command(m) => Owned::Command(*m),
            Msg::Request(m) => Owned::Request(*m),
            Msg::Velocity(m) => Owned::Velocity(*m),
            Msg::Phase(m) => Owned::Phase(*m),
            Msg::Status(m) => Owned::Status(*m),
            Msg::Event(m) => Owned::Event(*m),
            Msg::Restore(m) => Owned::Restore(*m),
            Msg::Timing(m) => Owned::Timing(*m),
            Msg::Progress(m) => Owned::Progress(*m),
        }
    }

    /// The message, borrowed.
    pub fn as_msg(&self) -> Msg<'_> {
        match self {
            Owned::State(m) => Msg::State(m),
            Owned::Command(m) => Msg::Command(m),
            Owned::Request(m) => Msg::Request(m),
            Owned::Velocity(m) => Msg::Velocity(m),
            Owned::Phase(m) => Msg::Phase(m),
            Owned::Status(m) => Msg::Status(m),
            Owned::Event(m) => Msg::Event(m),
            Owned::Restore(m) => Msg::Restore(m),
            Owned::Timing(m) => Msg::Timing(m),
            Owned::Progress(m) => Msg::Progress(m),
        }
    }

    fn header_mut(&mut self) -> &mut tandem_messages::Header {
        match self {
            Owned::State(m) | Owned::Restore(m) => m.header_mut(),
            Owned::Command(m) => m.header_mut(),
            Owned::Request(m) => m.header_mut(),
            Owned::Velocity(m) => m.header_mut(),
            Owned::Phase(m) => m.header_mut(),
            Owned::Status(m) => m.header_mut(),
            Owned::Event(m) => m.header_mut(),
            Owned::Timing(m) => m.header_mut(),
            Owned::Progress(m) => m.header_mut(),
        }
    }
}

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
    /// What [`Io::newest_state`] finds, per topic.
    pub states: Vec<(TopicId, PlantState)>,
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
            .filter_map(|m| match m {
                Owned::Command(c) => Some(*c),
                _ => None,
            })
            .collect()
    }

    /// The events among `sent`.
    pub fn events(&self) -> Vec<ProcessEvent> {
        self.sent
            .iter()
            .filter_map(|m| match m {
                Owned::Event(e) => Some(*e),
                _ => None,
            })
            .collect()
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

    fn newest_state(
        &mut self,
        topic: TopicId,
        _patience: Duration,
    ) -> Result<Option<PlantState>, IoError> {
        Ok(self
            .states
            .iter()
            .rev()
            .find(|(t, _)| *t == topic)
            .map(|(_, s)| *s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
