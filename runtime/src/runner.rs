//! Drives a [`Process`] on the run's bus: the one loop every process shares.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tandem_bus::{
    Bus, BusError, Inbox, Outbox, Topic, TopicId, Wake, COMMAND, COOP_REQUEST, COOP_VELOCITY,
    EVENTS, LOGGER_PROGRESS, PHASE, PLANT_STATE, RESTORE, STATUS, TIMING,
};
use tandem_messages::protocol::HEARTBEAT_INTERVAL;
use tandem_messages::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, EventKind, LoggerProgress, MissionPhase,
    Payload, PlantState, PlantTiming, ProcessEvent, Role,
};

use crate::args::{Mode, RunArgs};
use crate::node::{Io, IoError, Msg, Next, Process, Spec, Woken};
use crate::rt::{self, now_ns, stopping};
use crate::topology::Topology;

/// Why a process stopped before its end.
#[derive(Debug, thiserror::Error)]
pub enum RunError<E: std::error::Error + 'static> {
    #[error(transparent)]
    Bus(BusError),
    #[error(transparent)]
    Io(IoError),
    #[error(transparent)]
    Process(E),
    #[error("installing the stop signal handlers")]
    Signal(#[source] std::io::Error),
}

/// Runs `process` in the run `args` names until it finishes or a stop signal comes.
pub fn run<P: Process>(
    mut process: P,
    args: &RunArgs,
    topology: &Topology,
) -> Result<(), RunError<P::Error>> {
    let spec = process.spec();
    let bus = Bus::join(&args.run(), &spec.role).map_err(RunError::Bus)?;
    let stop = rt::stop_flag().map_err(RunError::Signal)?;
    let mut io = BusIo::open(&bus, &spec, topology, Arc::clone(&stop)).map_err(RunError::Bus)?;
    if args.mode == Mode::Realtime {
        let warnings = match spec.priority {
            crate::Priority::Fifo(p) => rt::realtime_setup(p),
            crate::Priority::Nice(n) => rt::nice(n).into_iter().collect(),
            crate::Priority::Normal => Vec::new(),
        };
        for w in warnings {
            eprintln!("warning: {w}");
        }
    }
    let mut next = process.start(&mut io).map_err(RunError::Process)?;
    let ready = ProcessEvent::new(
        EventKind::Ready,
        &spec.role.to_string(),
        &process.ready_text(),
    );
    io.send(Msg::Event(&ready)).map_err(RunError::Io)?;
    loop {
        if stopping(&stop) {
            break;
        }
        io.heartbeat().map_err(RunError::Bus)?;
        let by_event = match next {
            Next::Finish => break,
            Next::Wait(d) => io.wait(d).map_err(RunError::Bus)?,
            Next::Until(deadline) => {
                rt::sleep_until(deadline);
                io.poll().map_err(RunError::Bus)?
            }
        };
        let at_ns = now_ns();
        let received = io.deliver(&mut process)?;
        let woken = Woken {
            by_event,
            at_ns,
            received,
        };
        next = process.wake(woken, &mut io).map_err(RunError::Process)?;
    }
    io.deliver(&mut process)?;
    process.stop(&mut io).map_err(RunError::Process)
}

/// One subscriber of any topic.
enum AnyInbox {
    State(Inbox<PlantState>),
    Command(Inbox<Command>),
    Request(Inbox<CoopRequest>),
    Velocity(Inbox<CoopVelocity>),
    Phase(Inbox<MissionPhase>),
    Status(Inbox<ControllerStatus>),
    Event(Inbox<ProcessEvent>),
    Restore(Inbox<PlantState>),
    Timing(Inbox<PlantTiming>),
    Progress(Inbox<LoggerProgress>),
}

impl AnyInbox {
    fn open(bus: &Bus, topic: TopicId) -> Result<Self, BusError> {
        Ok(match topic {
            TopicId::State => AnyInbox::State(bus.inbox(&PLANT_STATE)?),
            TopicId::Command => AnyInbox::Command(bus.inbox(&COMMAND)?),
            TopicId::Request => AnyInbox::Request(bus.inbox(&COOP_REQUEST)?),
            TopicId::Velocity => AnyInbox::Velocity(bus.inbox(&COOP_VELOCITY)?),
            TopicId::Phase => AnyInbox::Phase(bus.inbox(&PHASE)?),
            TopicId::Status => AnyInbox::Status(bus.inbox(&STATUS)?),
            TopicId::Events => AnyInbox::Event(bus.inbox(&EVENTS)?),
            TopicId::Restore => AnyInbox::Restore(bus.inbox(&RESTORE)?),
            TopicId::Timing => AnyInbox::Timing(bus.inbox(&TIMING)?),
            TopicId::Progress => AnyInbox::Progress(bus.inbox(&LOGGER_PROGRESS)?),
        })
    }

    fn topic(&self) -> TopicId {
        match self {
            AnyInbox::State(_) => TopicId::State,
            AnyInbox::Command(_) => TopicId::Command,
            AnyInbox::Request(_) => TopicId::Request,
            AnyInbox::Velocity(_) => TopicId::Velocity,
            AnyInbox::Phase(_) => TopicId::Phase,
            AnyInbox::Status(_) => TopicId::Status,
            AnyInbox::Event(_) => TopicId::Events,
            AnyInbox::Restore(_) => TopicId::Restore,
            AnyInbox::Timing(_) => TopicId::Timing,
            AnyInbox::Progress(_) => TopicId::Progress,
        }
    }

    /// A publisher outside the run whose samples were dropped (once each), and the service.
    fn take_foreign(&self) -> Option<(u32, &'static str)> {
        let (pid, service) = match self {
            AnyInbox::State(i) => (i.take_foreign(), i.service()),
            AnyInbox::Command(i) => (i.take_foreign(), i.service()),
            AnyInbox::Request(i) => (i.take_foreign(), i.service()),
            AnyInbox::Velocity(i) => (i.take_foreign(), i.service()),
            AnyInbox::Phase(i) => (i.take_foreign(), i.service()),
            AnyInbox::Status(i) => (i.take_foreign(), i.service()),
            AnyInbox::Event(i) => (i.take_foreign(), i.service()),
            AnyInbox::Restore(i) => (i.take_foreign(), i.service()),
            AnyInbox::Timing(i) => (i.take_foreign(), i.service()),
            AnyInbox::Progress(i) => (i.take_foreign(), i.service()),
        };
        pid.map(|p| (p, service))
    }

    /// Calls `f` on every sample received since the last call, oldest first.
    fn drain(&self, mut f: impl FnMut(Msg<'_>)) -> Result<usize, BusError> {
        match self {
            AnyInbox::State(i) => i.drain(|m| f(Msg::State(m))),
            AnyInbox::Command(i) => i.drain(|m| f(Msg::Command(m))),
            AnyInbox::Request(i) => i.drain(|m| f(Msg::Request(m))),
            AnyInbox::Velocity(i) => i.drain(|m| f(Msg::Velocity(m))),
            AnyInbox::Phase(i) => i.drain(|m| f(Msg::Phase(m))),
            AnyInbox::Status(i) => i.drain(|m| f(Msg::Status(m))),
            AnyInbox::Event(i) => i.drain(|m| f(Msg::Event(m))),
            AnyInbox::Restore(i) => i.drain(|m| f(Msg::Restore(m))),
            AnyInbox::Timing(i) => i.drain(|m| f(Msg::Timing(m))),
            AnyInbox::Progress(i) => i.drain(|m| f(Msg::Progress(m))),
        }
    }
}

/// The publishers of a process, one per output topic.
#[derive(Default)]
struct Outboxes {
    state: Option<Outbox<PlantState>>,
    command: Option<Outbox<Command>>,
    request: Option<Outbox<CoopRequest>>,
    velocity: Option<Outbox<CoopVelocity>>,
    phase: Option<Outbox<MissionPhase>>,
    status: Option<Outbox<ControllerStatus>>,
    events: Option<Outbox<ProcessEvent>>,
    restore: Option<Outbox<PlantState>>,
    timing: Option<Outbox<PlantTiming>>,
    progress: Option<Outbox<LoggerProgress>>,
}

fn outbox<T: Payload>(
    bus: &Bus,
    topic: &Topic<T>,
    id: TopicId,
    topology: &Topology,
) -> Result<Option<Outbox<T>>, BusError> {
    bus.outbox(topic, &topology.wakes(id)).map(Some)
}

impl Outboxes {
    fn open(bus: &Bus, outputs: &[TopicId], topology: &Topology) -> Result<Self, BusError> {
        let mut o = Outboxes::default();
        for &id in outputs.iter().chain([TopicId::Events].iter()) {
            match id {
                TopicId::State => o.state = outbox(bus, &PLANT_STATE, id, topology)?,
                TopicId::Command => o.command = outbox(bus, &COMMAND, id, topology)?,
                TopicId::Request => o.request = outbox(bus, &COOP_REQUEST, id, topology)?,
                TopicId::Velocity => o.velocity = outbox(bus, &COOP_VELOCITY, id, topology)?,
                TopicId::Phase => o.phase = outbox(bus, &PHASE, id, topology)?,
                TopicId::Status => o.status = outbox(bus, &STATUS, id, topology)?,
                TopicId::Events if o.events.is_none() => {
                    o.events = outbox(bus, &EVENTS, id, topology)?;
                }
                TopicId::Events => {}
                TopicId::Restore => o.restore = outbox(bus, &RESTORE, id, topology)?,
                TopicId::Timing => o.timing = outbox(bus, &TIMING, id, topology)?,
                TopicId::Progress => o.progress = outbox(bus, &LOGGER_PROGRESS, id, topology)?,
            }
        }
        Ok(o)
    }
}

/// The ports of one process on the bus.
struct BusIo {
    role: Role,
    outs: Outboxes,
    inboxes: Vec<AnyInbox>,
    /// None for a process that polls (it has no wake-up service).
    wake: Option<Wake>,
    stop: Arc<AtomicBool>,
    heartbeat: ProcessEvent,
    last_beat: Instant,
}

/// `Some(outbox)` or the error that the process has no such output.
macro_rules! out {
    ($self:ident, $field:ident, $topic:expr) => {
        $self
            .outs
            .$field
            .as_mut()
            .ok_or_else(|| IoError::NotAnOutput {
                role: $self.role.clone(),
                topic: $topic,
            })?
    };
}

impl BusIo {
    fn open(
        bus: &Bus,
        spec: &Spec,
        topology: &Topology,
        stop: Arc<AtomicBool>,
    ) -> Result<Self, BusError> {
        let inboxes = spec
            .inputs
            .iter()
            .map(|&t| AnyInbox::open(bus, t))
            .collect::<Result<_, _>>()?;
        let wake = if topology.woken().contains(&spec.role) {
            Some(bus.wake()?)
        } else {
            None
        };
        Ok(Self {
            role: spec.role.clone(),
            outs: Outboxes::open(bus, &spec.outputs, topology)?,
            inboxes,
            wake,
            stop,
            heartbeat: ProcessEvent::new(EventKind::Heartbeat, &spec.role.to_string(), ""),
            last_beat: Instant::now(),
        })
    }

    /// Waits for a wake-up or `timeout` (a polling process sleeps); true when woken.
    fn wait(&self, timeout: Duration) -> Result<bool, BusError> {
        match &self.wake {
            Some(w) => w.wait(timeout),
            None => {
                if !timeout.is_zero() {
                    std::thread::sleep(timeout);
                }
                Ok(false)
            }
        }
    }

    /// Consumes pending wake-ups without waiting; true if there were any.
    fn poll(&self) -> Result<bool, BusError> {
        self.wake.as_ref().map_or(Ok(false), Wake::poll)
    }

    /// The heartbeat, at most every [`HEARTBEAT_INTERVAL`]. No allocation.
    fn heartbeat(&mut self) -> Result<(), BusError> {
        if self.last_beat.elapsed() >= HEARTBEAT_INTERVAL {
            self.last_beat = Instant::now();
            if let Some(events) = &mut self.outs.events {
                events.send(self.heartbeat)?;
            }
        }
        Ok(())
    }

    /// A fault event: `service` had samples of process `pid`, which is not of this run;
    /// they were dropped (once per publisher: no allocation per tick).
    fn foreign(&mut self, pid: u32, service: &str) -> Result<(), BusError> {
        let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
        let text = format!(
            "dropped samples on {service} from pid {pid} ({}): not a process of this run",
            comm.trim()
        );
        eprintln!("{text}");
        match self.outs.events.as_mut() {
            Some(events) => events.send(ProcessEvent::fault(&self.role.to_string(), 0, &text)),
            None => Ok(()),
        }
    }

    /// Delivers every input that arrived, topic by topic in the spec's order.
    fn deliver<P: Process>(&mut self, process: &mut P) -> Result<usize, RunError<P::Error>> {
        let inboxes = std::mem::take(&mut self.inboxes);
        let mut n = 0;
        let mut failed = None;
        for inbox in &inboxes {
            let got = inbox.drain(|m| {
                if failed.is_none() {
                    failed = process.input(m, self).err();
                }
                // A long backlog (a restarted logger's history) is no hang. A failed beat
                // fails again, and is returned, at the loop's own heartbeat.
                let _ = self.heartbeat();
            });
            let foreign = inbox.take_foreign();
            let reported = foreign.map_or(Ok(()), |(pid, service)| self.foreign(pid, service));
            match got.and_then(|k| reported.map(|()| k)) {
                Ok(k) => n += k,
                Err(e) => {
                    self.inboxes = inboxes;
                    return Err(RunError::Bus(e));
                }
            }
        }
        self.inboxes = inboxes;
        failed.map_or(Ok(n), |e| Err(RunError::Process(e)))
    }
}

impl Io for BusIo {
    fn send(&mut self, msg: Msg<'_>) -> Result<(), IoError> {
        let topic = msg.topic();
        match msg {
            Msg::State(m) => out!(self, state, topic).send(*m)?,
            Msg::Command(m) => out!(self, command, topic).send(*m)?,
            Msg::Request(m) => out!(self, request, topic).send(*m)?,
            Msg::Velocity(m) => out!(self, velocity, topic).send(*m)?,
            Msg::Phase(m) => out!(self, phase, topic).send(*m)?,
            Msg::Status(m) => out!(self, status, topic).send(*m)?,
            Msg::Event(m) => out!(self, events, topic).send(*m)?,
            Msg::Restore(m) => out!(self, restore, topic).send(*m)?,
            Msg::Timing(m) => out!(self, timing, topic).send(*m)?,
            Msg::Progress(m) => out!(self, progress, topic).send(*m)?,
        }
        Ok(())
    }

    fn refresh(&mut self, topic: TopicId) -> Result<(), IoError> {
        match topic {
            TopicId::State => out!(self, state, topic).refresh()?,
            TopicId::Command => out!(self, command, topic).refresh()?,
            TopicId::Request => out!(self, request, topic).refresh()?,
            TopicId::Velocity => out!(self, velocity, topic).refresh()?,
            TopicId::Phase => out!(self, phase, topic).refresh()?,
            TopicId::Status => out!(self, status, topic).refresh()?,
            TopicId::Events => out!(self, events, topic).refresh()?,
            TopicId::Restore => out!(self, restore, topic).refresh()?,
            TopicId::Timing => out!(self, timing, topic).refresh()?,
            TopicId::Progress => out!(self, progress, topic).refresh()?,
        }
        Ok(())
    }

    fn now_ns(&self) -> u64 {
        now_ns()
    }

    fn close_input(&mut self, topic: TopicId) -> Result<(), IoError> {
        self.inboxes.retain(|i| i.topic() != topic);
        Ok(())
    }

    fn newest_state(
        &mut self,
        topic: TopicId,
        patience: Duration,
    ) -> Result<Option<PlantState>, IoError> {
        let Some(inbox) = self.inboxes.iter().find(|i| i.topic() == topic) else {
            return Err(IoError::NotAnInput {
                role: self.role.clone(),
                topic,
            });
        };
        let started = Instant::now();
        loop {
            let mut newest = None;
            inbox.drain(|m| {
                if let Msg::State(s) | Msg::Restore(s) = m {
                    newest = Some(*s);
                }
            })?;
            if newest.is_some() {
                return Ok(newest);
            }
            if started.elapsed() >= patience || stopping(&self.stop) {
                return Ok(None);
            }
            self.wait(Duration::from_millis(20).min(patience))?;
        }
    }
}
