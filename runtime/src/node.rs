//! The lifecycle every process implements, and the ports it sees.

use std::time::Duration;

use tandem_bus::BusError;
pub use tandem_messages::topics::Msg;
use tandem_messages::topics::{Owned, Topic, TopicId};
use tandem_messages::{Payload, Role};

/// A port operation that failed.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("{} is not an output of {role}", .topic.name())]
    NotAnOutput { role: Role, topic: TopicId },
    #[error("{} is not an input of {role}", .topic.name())]
    NotAnInput { role: Role, topic: TopicId },
}

/// What a process does with the ports it was given.
pub trait Io {
    /// Publishes `msg` on its topic (header stamped with seq, epoch and clock) and wakes
    /// the topic's consumers. No allocation.
    fn send(&mut self, msg: Msg<'_>) -> Result<(), IoError>;
    /// Delivers the history of `topic` to subscribers that connected since the last send.
    /// Costs latency: call it while idle.
    fn refresh(&mut self, topic: TopicId) -> Result<(), IoError>;
    /// The monotonic clock (ns) that stamps every header.
    fn now_ns(&self) -> u64;
    /// Start only: the newest message on `topic` (an input of the process), waiting up to
    /// `patience` for one.
    fn newest(&mut self, topic: TopicId, patience: Duration) -> Result<Option<Owned>, IoError>;
    /// Start only: closes the input `topic`, read only by [`Io::newest`], so that
    /// the loop neither drains it nor costs its publisher a subscriber.
    fn close_input(&mut self, topic: TopicId) -> Result<(), IoError> {
        let _ = topic;
        Ok(())
    }
}

impl dyn Io + '_ {
    /// Start only: the newest payload on `topic` (an input of the process), waiting up to
    /// `patience` for one.
    pub fn newest_of<T: Payload>(
        &mut self,
        topic: Topic<T>,
        patience: Duration,
    ) -> Result<Option<T>, IoError> {
        Ok(self
            .newest(topic.id, patience)?
            .and_then(|m| m.payload(topic).copied()))
    }
}

/// How the runtime waits before it delivers the next inputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Next {
    /// Until woken (a consumed topic got a sample) or the timeout passes. A process with
    /// no wake-up service sleeps for the timeout.
    Wait(Duration),
    /// Sleep to this absolute deadline on the monotonic clock (ns), then take what came.
    Until(u64),
    /// Stop: the runtime calls [`Process::stop`] and the process exits.
    Finish,
}

/// What ended a wait, given to [`Process::wake`] after the inputs were delivered.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Woken {
    /// A wake-up event came (false: the timeout passed, or the deadline).
    pub by_event: bool,
    /// When the wait ended (monotonic ns).
    pub at_ns: u64,
    /// Messages delivered since the last wake.
    pub received: usize,
}

impl Woken {
    /// Woken by an event at `at_ns`, with one message delivered (what a test feeds).
    pub fn event_at(at_ns: u64) -> Self {
        Self {
            by_event: true,
            at_ns,
            received: 1,
        }
    }
}

/// What a process is, for the runtime to set it up.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Spec {
    /// Who it is.
    pub role: Role,
    /// Topics it reads, in the order they are drained after each wait.
    pub inputs: Vec<TopicId>,
    /// Topics it publishes (the events topic is always open, heartbeat and ready, but for
    /// an observer).
    pub outputs: Vec<TopicId>,
    /// How it is scheduled in real-time mode.
    pub priority: Priority,
}

impl Spec {
    /// Whether it only watches the run (`tandem top`, `tandem record`): it publishes nothing,
    /// not even a ready event or heartbeats, so it takes no publisher slot of the run.
    pub fn is_observer(&self) -> bool {
        matches!(self.role, Role::Observer(_))
    }
}

/// How a process is scheduled in real-time mode (lockstep: always normal).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Priority {
    /// The loop of a tick: SCHED_FIFO at this priority, memory locked.
    Fifo(i32),
    /// Normal scheduling at this nice value: below every SCHED_FIFO loop, above a
    /// machine's other work (a negative value needs CAP_SYS_NICE).
    Nice(i32),
    /// As it was started.
    Normal,
}

/// A process of the run: started, fed its inputs, woken, stopped.
///
/// The runtime calls [`start`](Process::start) once, sends the ready event, then loops:
/// wait as the last [`Next`] says, deliver every input that arrived (in [`Spec::inputs`]
/// order) through [`input`](Process::input), then call [`wake`](Process::wake). On
/// [`Next::Finish`] or a stop signal it delivers what is left and calls
/// [`stop`](Process::stop).
pub trait Process {
    /// The process's own failures; port failures convert into it.
    type Error: std::error::Error + Send + Sync + 'static + From<IoError>;

    /// Its role, ports and priority.
    fn spec(&self) -> Spec;

    /// Before the ready event: take what a restart needs from the run, say how to wait.
    fn start(&mut self, io: &mut dyn Io) -> Result<Next, Self::Error>;

    /// The text of its ready event.
    fn ready_text(&self) -> String {
        "ready".into()
    }

    /// One message of an input topic.
    fn input(&mut self, msg: Msg<'_>, io: &mut dyn Io) -> Result<(), Self::Error>;

    /// After the inputs of one wait: act, and say how to wait next.
    fn wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, Self::Error>;

    /// The end (finished, or a stop signal): last messages, files closed.
    fn stop(&mut self, io: &mut dyn Io) -> Result<(), Self::Error>;
}
