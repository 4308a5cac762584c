//! Drives a [`Process`] on the run's bus: the one loop every process shares.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tandem_bus::{Bus, BusError, Inbox, Outbox, Wake};
use tandem_messages::protocol::HEARTBEAT_INTERVAL;
use tandem_messages::topics::{Owned, Topic, TopicId, Visit, EVENTS};
use tandem_messages::{EventKind, Payload, ProcessEvent, Role};

use crate::args::{Mode, RunArgs};
use crate::misfits::{Misfits, Verdict};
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
    let bus = Bus::join(&args.run(), &spec.role).map_err(|e| RunError::Bus(e.into()))?;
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
    if !spec.is_observer() {
        let ready = ProcessEvent::new(
            EventKind::Ready,
            &spec.role.to_string(),
            &process.ready_text(),
        );
        io.send(Msg::Event(&ready)).map_err(RunError::Io)?;
    }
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

/// A subscriber of any topic, behind its topic's typed handle.
trait AnyInbox {
    fn topic(&self) -> TopicId;
    /// A publisher outside the run whose samples were dropped (once each), and the service.
    fn take_foreign(&self) -> Option<(u32, &'static str)>;
    /// Calls `f` on the samples received since the last call, oldest first.
    fn drain(&self, f: &mut dyn FnMut(Msg<'_>)) -> Result<usize, BusError>;
}

impl<T: Payload> AnyInbox for (Topic<T>, Inbox<T>) {
    fn topic(&self) -> TopicId {
        self.0.id
    }

    fn take_foreign(&self) -> Option<(u32, &'static str)> {
        self.1.take_foreign().map(|pid| (pid, self.1.service()))
    }

    fn drain(&self, f: &mut dyn FnMut(Msg<'_>)) -> Result<usize, BusError> {
        let topic = self.0;
        Ok(self.1.drain(|m| f(topic.msg(m)))?)
    }
}

/// A publisher of any topic.
trait AnyOutbox {
    /// Sends `msg` (a message of its topic).
    fn send(&mut self, msg: Msg<'_>) -> Result<(), BusError>;
    fn refresh(&self) -> Result<(), BusError>;
}

impl<T: Payload> AnyOutbox for (Topic<T>, Outbox<T>) {
    fn send(&mut self, msg: Msg<'_>) -> Result<(), BusError> {
        // Only messages of its topic are routed here (`Outboxes` is indexed by topic).
        match self.0.payload(msg) {
            Some(v) => Ok(self.1.send(*v)?),
            None => Ok(()),
        }
    }

    fn refresh(&self) -> Result<(), BusError> {
        Ok(self.1.refresh()?)
    }
}

/// Opens a topic's inbox.
struct OpenInbox<'a>(&'a Bus);

impl Visit for OpenInbox<'_> {
    type Out = Result<Box<dyn AnyInbox>, BusError>;
    fn visit<T: Payload>(self, topic: Topic<T>) -> Self::Out {
        Ok(Box::new((topic, self.0.inbox(&topic)?)))
    }
}

/// Opens a topic's outbox, waking the topic's consumers.
struct OpenOutbox<'a>(&'a Bus, &'a Topology);

impl Visit for OpenOutbox<'_> {
    type Out = Result<Box<dyn AnyOutbox>, BusError>;
    fn visit<T: Payload>(self, topic: Topic<T>) -> Self::Out {
        let outbox = self.0.outbox(&topic, &self.1.wakes(topic.id))?;
        Ok(Box::new((topic, outbox)))
    }
}

/// The publishers of a process, one per output topic, by topic.
struct Outboxes(Vec<Option<Box<dyn AnyOutbox>>>);

impl Outboxes {
    /// The outboxes of `spec`'s outputs, and of the events (heartbeat, ready) unless it is
    /// an observer, which takes no publisher slot of the run.
    fn open(bus: &Bus, spec: &Spec, topology: &Topology) -> Result<Self, BusError> {
        let mut o: Vec<Option<Box<dyn AnyOutbox>>> = TopicId::ALL.iter().map(|_| None).collect();
        let events = (!spec.is_observer()).then_some(TopicId::Events);
        for &id in spec.outputs.iter().chain(events.iter()) {
            if o[id as usize].is_none() {
                o[id as usize] = Some(id.visit(OpenOutbox(bus, topology))?);
            }
        }
        Ok(Outboxes(o))
    }

    fn get(&mut self, topic: TopicId) -> Option<&mut Box<dyn AnyOutbox>> {
        self.0[topic as usize].as_mut()
    }
}

/// The ports of one process on the bus.
struct BusIo {
    role: Role,
    outs: Outboxes,
    inboxes: Vec<Box<dyn AnyInbox>>,
    /// None for a process that polls (it has no wake-up service).
    wake: Option<Wake>,
    stop: Arc<AtomicBool>,
    heartbeat: ProcessEvent,
    last_beat: Instant,
    misfits: Misfits,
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
            .map(|&t| t.visit(OpenInbox(bus)))
            .collect::<Result<_, _>>()?;
        let wake = if topology.woken().contains(&spec.role) {
            Some(bus.wake()?)
        } else {
            None
        };
        Ok(Self {
            role: spec.role.clone(),
            outs: Outboxes::open(bus, spec, topology)?,
            inboxes,
            wake,
            stop,
            heartbeat: ProcessEvent::new(EventKind::Heartbeat, &spec.role.to_string(), ""),
            last_beat: Instant::now(),
            misfits: Misfits::new(topology.sizes()),
        })
    }

    /// Waits for a wake-up or `timeout` (a polling process sleeps); true when woken.
    fn wait(&self, timeout: Duration) -> Result<bool, BusError> {
        match &self.wake {
            Some(w) => Ok(w.wait(timeout)?),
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
        Ok(self.wake.as_ref().map_or(Ok(false), Wake::poll)?)
    }

    /// The heartbeat, at most every [`HEARTBEAT_INTERVAL`]. No allocation.
    fn heartbeat(&mut self) -> Result<(), BusError> {
        if self.last_beat.elapsed() >= HEARTBEAT_INTERVAL {
            self.last_beat = Instant::now();
            if let Some(events) = self.outs.get(TopicId::Events) {
                events.send(EVENTS.msg(&self.heartbeat))?;
            }
        }
        Ok(())
    }

    /// A fault event: `service` had samples of process `pid`, which is not of this run;
    /// they were dropped (once per publisher: no allocation per tick).
    fn foreign(&mut self, pid: u32, service: &str) -> Result<(), BusError> {
        // The command line last: an event's text is bounded, and cuts only that.
        let text = format!(
            "dropped samples on {service} from pid {pid}: not a process of this run (`{}`)",
            tandem_bus::command_of(pid)
        );
        eprintln!("{text}");
        let fault = ProcessEvent::fault(&self.role.to_string(), 0, &text);
        match self.outs.get(TopicId::Events) {
            Some(events) => events.send(EVENTS.msg(&fault)),
            None => Ok(()),
        }
    }

    /// Whether `m` fits the run; a misfit is dropped, and reported the first time on its
    /// topic (a failed report is the events outbox's to return at the next send).
    fn admit(&mut self, m: Msg<'_>) -> bool {
        match self.misfits.judge(&self.role, m, tandem_bus::wall_ns()) {
            Verdict::Fits => true,
            Verdict::Drop => false,
            Verdict::Report(fault) => {
                if let Some(events) = self.outs.get(TopicId::Events) {
                    let _ = events.send(EVENTS.msg(&fault));
                }
                false
            }
        }
    }

    /// Delivers every input that arrived, topic by topic in the spec's order.
    fn deliver<P: Process>(&mut self, process: &mut P) -> Result<usize, RunError<P::Error>> {
        let inboxes = std::mem::take(&mut self.inboxes);
        let mut n = 0;
        let mut failed = None;
        for inbox in &inboxes {
            let got = inbox.drain(&mut |m| {
                if failed.is_none() && self.admit(m) {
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

impl BusIo {
    /// The outbox of `topic`, or the error that the process has no such output.
    fn outbox(&mut self, topic: TopicId) -> Result<&mut Box<dyn AnyOutbox>, IoError> {
        // The role is cloned for the error only: a send allocates nothing.
        let role = &self.role;
        self.outs.0[topic as usize]
            .as_mut()
            .ok_or_else(|| IoError::NotAnOutput {
                role: role.clone(),
                topic,
            })
    }
}

impl Io for BusIo {
    fn send(&mut self, msg: Msg<'_>) -> Result<(), IoError> {
        Ok(self.outbox(msg.topic())?.send(msg)?)
    }

    fn refresh(&mut self, topic: TopicId) -> Result<(), IoError> {
        Ok(self.outbox(topic)?.refresh()?)
    }

    fn now_ns(&self) -> u64 {
        now_ns()
    }

    fn close_input(&mut self, topic: TopicId) -> Result<(), IoError> {
        self.inboxes.retain(|i| i.topic() != topic);
        Ok(())
    }

    fn newest(&mut self, topic: TopicId, patience: Duration) -> Result<Option<Owned>, IoError> {
        let Some(inbox) = self.inboxes.iter().find(|i| i.topic() == topic) else {
            return Err(IoError::NotAnInput {
                role: self.role.clone(),
                topic,
            });
        };
        let started = Instant::now();
        loop {
            let mut newest = None;
            let misfits = &self.misfits;
            inbox.drain(&mut |m| {
                if misfits.fits(m, tandem_bus::wall_ns()) {
                    newest = Some(Owned::of(m));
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

#[cfg(test)]
mod tests {
    use tandem_bus::Run;
    use tandem_messages::PlantState;
    use tandem_testkit::{allocations_in, CountingAlloc};

    use super::*;
    use crate::node::Priority;
    use crate::topology::topology;

    #[global_allocator]
    static GLOBAL: CountingAlloc = CountingAlloc;

    /// Allocations iceoryx2 0.10 makes per published sample (see bus/tests/bus.rs).
    const ICEORYX2_PER_LOAN: usize = 1;

    #[test]
    fn a_send_through_the_erased_outboxes_allocates_only_iceoryx2s_loan() {
        let prefix = Run::fresh_prefix();
        let run = Run::new(
            prefix.clone(),
            std::env::temp_dir().join("tandem").join(&prefix),
        );
        let topology = topology(false);
        let bus = Bus::join(&run, &Role::Plant).unwrap();
        let services = bus.create_all(&topology.woken()).unwrap();
        let spec = Spec {
            role: Role::Plant,
            inputs: vec![],
            outputs: vec![TopicId::State],
            priority: Priority::Normal,
        };
        let stop = Arc::new(AtomicBool::new(false));
        let mut io = BusIo::open(&bus, &spec, &topology, stop).unwrap();
        let mut state = PlantState::default();
        // Warm-up: the first sends may set up connections.
        for k in 0..10 {
            state.header.tick = k;
            io.send(Msg::State(&state)).unwrap();
        }
        const SENDS: usize = 1000;
        let mut sending = 0;
        for k in 10..10 + SENDS as u64 {
            state.header.tick = k;
            sending += allocations_in(|| io.send(Msg::State(&state)).unwrap());
        }
        assert_eq!(
            sending,
            SENDS * ICEORYX2_PER_LOAN,
            "{SENDS} sends allocated {sending} times: more than iceoryx2's own loans"
        );
        drop((io, services, bus));
        run.remove_files().unwrap();
    }
}
