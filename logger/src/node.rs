//! The logger as a [`Process`]: records every topic it drains, reports its progress (the
//! lockstep plant paces itself on it), flushes on time. Not in the control loop: it polls
//! every millisecond while idle (the subscriber buffers hold 128 samples per topic).
//!
//! As an observer ([`Logger::observer`], `tandem record`) it publishes nothing, so that it
//! can never pace or disturb the run, counts the plant states it missed, and ends on its
//! own: the plant's shutdown (after [`SHUTDOWN_DRAIN`](crate::observe::SHUTDOWN_DRAIN)), the run's root gone, or a duration.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use tandem_bus::{Channel, TopicId};
use tandem_messages::protocol::LOGGER_PROGRESS_EVERY;
use tandem_messages::{EventKind, LoggerProgress, Role};
use tandem_runtime::{Io, IoError, Msg, Next, Priority, Process, Spec, Woken};

use crate::observe::{EndReason, EndWatch, Linger, Observe, RecordStatus, TickGaps, STATUS_EVERY};
use tandem_recording::{RecordError, Recorder};

/// How long the logger sleeps when a poll found nothing.
const IDLE_POLL: Duration = Duration::from_millis(1);

/// The logger's nice value in real-time mode: it outweighs a nice-0 process about 9 to 1
/// (CFS weights), and stays below the SCHED_FIFO loops it records.
pub const LOGGER_NICE: i32 = -10;

/// A logger failure.
#[derive(Debug, thiserror::Error)]
pub enum LoggerError {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// An observer's state: its options and what it saw.
struct Observer {
    opts: Observe,
    end: EndWatch,
    gaps: TickGaps,
    /// When the status and the root were last looked at (ns).
    looked_ns: Option<u64>,
    ended: Option<EndReason>,
}

impl Observer {
    /// At most every [`STATUS_EVERY`]: the status, and whether the root is still there.
    fn look(&mut self, now_ns: u64, rec: &Recorder, path: &std::path::Path) {
        if self
            .looked_ns
            .is_some_and(|l| now_ns < l + STATUS_EVERY.as_nanos() as u64)
        {
            return;
        }
        self.looked_ns = Some(now_ns);
        if !self.opts.root.exists() {
            self.end.root_gone();
        }
        self.report(now_ns, rec, path, false);
    }

    fn report(&mut self, now_ns: u64, rec: &Recorder, path: &std::path::Path, done: bool) {
        let status = RecordStatus {
            messages: rec.messages(),
            bytes: std::fs::metadata(path).map_or(0, |m| m.len()),
            topics: rec.topics_recorded(),
            seconds: self.end.elapsed_s(now_ns),
            dropped: self.gaps.dropped,
            done,
        };
        if let Some(f) = &mut self.opts.status {
            f(&status);
        }
    }
}

/// The logger process: a [`Recorder`] fed from the bus.
pub struct Logger {
    rec: Option<Recorder>,
    path: PathBuf,
    reported: Option<u64>,
    observer: Option<Observer>,
    /// Set when the supervisor died (see [`Logger::lingering`]).
    orphaned: Option<Arc<AtomicBool>>,
    linger: Linger,
}

impl Logger {
    /// Records into `rec`, which writes `path`, as the run's logger (it reports its
    /// progress, which paces the lockstep plant).
    pub fn new(rec: Recorder, path: PathBuf) -> Self {
        Self {
            rec: Some(rec),
            path,
            reported: None,
            observer: None,
            orphaned: None,
            linger: Linger::default(),
        }
    }

    /// When `orphaned` is set (the supervisor died: [`tandem_runtime::rt::linger_flag`])
    /// it records on until the plant's last state has come, then finishes ([`Linger`]).
    pub fn lingering(mut self, orphaned: Arc<AtomicBool>) -> Self {
        self.orphaned = Some(orphaned);
        self
    }

    /// Whether the supervisor died and the recording may end now.
    fn linger_done(&mut self, now_ns: u64) -> bool {
        let Some(flag) = &self.orphaned else {
            return false;
        };
        if tandem_runtime::rt::stopping(flag) {
            self.linger.orphaned(now_ns);
        }
        self.linger.done(now_ns)
    }

    /// Records into `rec`, which writes `path`, as an observer of the run: no progress
    /// (nothing paces on it), it ends on its own (see [`Observe`]).
    pub fn observer(rec: Recorder, path: PathBuf, opts: Observe) -> Self {
        let end = EndWatch::new(opts.duration);
        Self {
            observer: Some(Observer {
                opts,
                end,
                gaps: TickGaps::default(),
                looked_ns: None,
                ended: None,
            }),
            ..Self::new(rec, path)
        }
    }

    /// Plant states missed so far (an observer falls behind; the run's logger paces).
    pub fn dropped_states(&self) -> u64 {
        self.observer.as_ref().map_or(0, |o| o.gaps.dropped)
    }

    /// Why the observer stopped (None: it was stopped, or it is not an observer).
    pub fn ended(&self) -> Option<EndReason> {
        self.observer.as_ref().and_then(|o| o.ended)
    }

    fn rec(&mut self) -> &mut Recorder {
        self.rec.as_mut().expect("the recorder lives until stop")
    }

    /// The progress to report now, if the recording moved on far enough.
    fn progress_due(&mut self) -> Option<LoggerProgress> {
        let tick = self.rec.as_ref()?.last_state_tick()?;
        if self
            .reported
            .is_some_and(|r| tick < r + LOGGER_PROGRESS_EVERY)
        {
            return None;
        }
        self.reported = Some(tick);
        let mut p = LoggerProgress::default();
        p.header.tick = tick;
        Some(p)
    }
}

impl Process for Logger {
    type Error = LoggerError;

    fn spec(&self) -> Spec {
        use TopicId::*;
        // The run's recorder is not a loop of the tick, but it must keep up with one:
        // beside SCHED_FIFO processes that leave little CPU, at nice 0 it lost whole
        // seconds of messages to a parallel build (docs/BENCHMARKS.md, "Across hosts").
        // An observer is a user's tool and asks for nothing.
        let (role, outputs, priority) = match &self.observer {
            None => (Role::Logger, vec![Progress], Priority::Nice(LOGGER_NICE)),
            Some(o) => (
                Role::observer(o.opts.name.clone()),
                vec![],
                Priority::Normal,
            ),
        };
        Spec {
            role,
            // Every recorded topic of the table.
            inputs: TopicId::ALL
                .iter()
                .copied()
                .filter(|t| t.info().channel != Channel::None)
                .collect(),
            outputs,
            priority,
        }
    }

    fn start(&mut self, io: &mut dyn Io) -> Result<Next, LoggerError> {
        if let Some(o) = &mut self.observer {
            o.end.start(io.now_ns());
        }
        Ok(Next::Wait(Duration::ZERO))
    }

    fn ready_text(&self) -> String {
        format!("recording to {}", self.path.display())
    }

    fn input(&mut self, msg: Msg<'_>, io: &mut dyn Io) -> Result<(), LoggerError> {
        if let Msg::Event(e) = msg {
            if e.is(EventKind::Shutdown) && e.role() == Ok(Role::Plant) {
                self.linger.shutdown(io.now_ns());
            }
        }
        if let Some(o) = &mut self.observer {
            match msg {
                Msg::State(s) => o.gaps.see(s.header.tick),
                Msg::Event(e) if e.is(EventKind::Shutdown) && e.role() == Ok(Role::Plant) => {
                    o.end.shutdown(io.now_ns());
                }
                _ => {}
            }
        }
        // Heartbeats only prove life to the supervisor.
        if let Msg::Event(e) = msg {
            if e.is(EventKind::Heartbeat) {
                return Ok(());
            }
        }
        self.rec().record(msg)?;
        Ok(())
    }

    fn wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, LoggerError> {
        if self.observer.is_none() {
            if let Some(p) = self.progress_due() {
                io.send(Msg::Progress(&p))?;
            }
        }
        self.rec().flush_if_due()?;
        if self.linger_done(io.now_ns()) {
            return Ok(Next::Finish);
        }
        if let (Some(o), Some(rec)) = (&mut self.observer, &self.rec) {
            let now = io.now_ns();
            o.look(now, rec, &self.path);
            if let Some(reason) = o.end.done(now) {
                o.ended = Some(reason);
                return Ok(Next::Finish);
            }
        }
        Ok(Next::Wait(if woken.received == 0 {
            IDLE_POLL
        } else {
            Duration::ZERO
        }))
    }

    fn stop(&mut self, io: &mut dyn Io) -> Result<(), LoggerError> {
        let Some(rec) = self.rec.take() else {
            return Ok(());
        };
        if let Some(o) = &mut self.observer {
            o.report(io.now_ns(), &rec, &self.path, true);
        }
        let n = rec.messages();
        rec.finish()?;
        eprintln!("recorded {n} messages to {}", self.path.display());
        if let Some(o) = &self.observer {
            let why = o.ended.map_or("stopped".to_string(), |r| r.to_string());
            eprintln!("{why} after {:.1} s", o.end.elapsed_s(io.now_ns()));
            if o.gaps.dropped > 0 {
                eprintln!(
                    "fell behind: {} plant states dropped ({} gaps)",
                    o.gaps.dropped, o.gaps.gaps
                );
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::ProcessEvent;
    use tandem_runtime::{MemoryIo, Owned};
    use tandem_testkit::state;

    fn logger(name: &str) -> (Logger, PathBuf) {
        let mission = tandem_testkit::mission("cooperative");
        let dir = std::env::temp_dir().join(format!("tandem-logger-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{name}.mcap"));
        let rec = Recorder::create(&path, &mission).unwrap();
        (Logger::new(rec, path.clone()), path)
    }

    #[test]
    fn progress_is_reported_every_few_recorded_ticks() {
        let (mut l, _) = logger("progress");
        let mut io = MemoryIo::at(0);
        let mut progress = Vec::new();
        for k in 0..20 {
            l.input(Msg::State(&state(k)), &mut io).unwrap();
            l.wake(
                Woken {
                    received: 1,
                    ..Woken::default()
                },
                &mut io,
            )
            .unwrap();
            for m in io.take() {
                if let Owned::Progress(p) = m {
                    progress.push(p.header.tick);
                }
            }
        }
        assert_eq!(progress, [0, 8, 16]);
    }

    #[test]
    fn it_polls_only_when_a_poll_found_nothing_and_skips_heartbeats() {
        let (mut l, _) = logger("poll");
        let mut io = MemoryIo::at(0);
        let busy = l
            .wake(
                Woken {
                    received: 3,
                    ..Woken::default()
                },
                &mut io,
            )
            .unwrap();
        let idle = l.wake(Woken::default(), &mut io).unwrap();
        assert_eq!(
            (busy, idle),
            (Next::Wait(Duration::ZERO), Next::Wait(IDLE_POLL))
        );
        let beat = ProcessEvent::new(EventKind::Heartbeat, "plant", "");
        l.input(Msg::Event(&beat), &mut io).unwrap();
        assert_eq!(l.rec().messages(), 0);
        l.input(
            Msg::Event(&ProcessEvent::new(EventKind::Ready, "plant", "ready")),
            &mut io,
        )
        .unwrap();
        assert_eq!(l.rec().messages(), 1);
        l.stop(&mut io).unwrap();
    }

    fn observer(name: &str, root: PathBuf, duration: Option<Duration>) -> (Logger, PathBuf) {
        let (l, path) = logger(name);
        let rec = l.rec.expect("a recorder");
        let opts = Observe {
            name: format!("record{name}"),
            root,
            duration,
            status: None,
        };
        (Logger::observer(rec, path.clone(), opts), path)
    }

    fn busy() -> Woken {
        Woken {
            received: 1,
            ..Woken::default()
        }
    }

    #[test]
    fn with_its_supervisor_dead_it_records_the_plants_last_state_then_finishes() {
        let (l, path) = logger("orphaned");
        let orphaned = Arc::new(AtomicBool::new(false));
        let mut l = l.lingering(Arc::clone(&orphaned));
        let mut io = MemoryIo::at(0);
        l.start(&mut io).unwrap();
        l.input(Msg::State(&state(1)), &mut io).unwrap();
        assert_ne!(l.wake(busy(), &mut io).unwrap(), Next::Finish);
        orphaned.store(true, std::sync::atomic::Ordering::Relaxed);
        assert_ne!(
            l.wake(busy(), &mut io).unwrap(),
            Next::Finish,
            "the plant is on"
        );
        io.advance(Duration::from_millis(2));
        l.input(Msg::State(&state(2)), &mut io).unwrap();
        let end = ProcessEvent::new(EventKind::Shutdown, "plant", "finished");
        l.input(Msg::Event(&end), &mut io).unwrap();
        assert_ne!(l.wake(busy(), &mut io).unwrap(), Next::Finish, "draining");
        io.advance(crate::observe::SHUTDOWN_DRAIN);
        assert_eq!(l.wake(busy(), &mut io).unwrap(), Next::Finish);
        l.stop(&mut io).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let topics: Vec<String> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap().channel.topic.clone())
            .filter(|t| t != tandem_recording::topics::TF && t != tandem_recording::topics::SCENE)
            .collect();
        assert_eq!(topics, ["/plant/state", "/plant/state", "/events"]);
    }

    #[test]
    fn an_observer_sends_no_progress_and_has_no_progress_output() {
        let root = std::env::temp_dir();
        let (mut l, _) = observer("quiet", root, None);
        let spec = l.spec();
        assert_eq!(spec.role, Role::observer("recordquiet"));
        assert!(spec.outputs.is_empty(), "{:?}", spec.outputs);
        assert!(spec.inputs.contains(&TopicId::State));
        let mut io = MemoryIo::at(0);
        l.start(&mut io).unwrap();
        for k in 0..40 {
            l.input(Msg::State(&state(k)), &mut io).unwrap();
            assert_eq!(l.wake(busy(), &mut io).unwrap(), Next::Wait(Duration::ZERO));
            io.advance(Duration::from_millis(1));
        }
        assert!(io.sent.is_empty(), "{:?}", io.sent);
        // The states, the scene, and the transforms every 10 ms of the run (dt 5 ms).
        assert_eq!(l.rec().messages(), 40 + 1 + 20);
        l.stop(&mut io).unwrap();
        assert!(io.sent.is_empty());
        // The run's logger reports on the same input.
        assert_eq!(
            Logger::new(logger("loud").0.rec.unwrap(), "x".into())
                .spec()
                .outputs,
            [TopicId::Progress]
        );
    }

    #[test]
    fn an_observer_counts_missed_states_and_ends_after_the_shutdown_drain() {
        let (mut l, _) = observer("gaps", std::env::temp_dir(), None);
        let mut io = MemoryIo::at(0);
        l.start(&mut io).unwrap();
        for k in [10, 11, 14, 15, 20] {
            l.input(Msg::State(&state(k)), &mut io).unwrap();
        }
        assert_eq!(l.dropped_states(), 6);
        // Another process's shutdown is not the run's end.
        let other = ProcessEvent::new(EventKind::Shutdown, "controller.left", "");
        l.input(Msg::Event(&other), &mut io).unwrap();
        io.advance(Duration::from_secs(1));
        assert_eq!(l.wake(busy(), &mut io).unwrap(), Next::Wait(Duration::ZERO));
        let end = ProcessEvent::new(EventKind::Shutdown, "plant", "finished");
        l.input(Msg::Event(&end), &mut io).unwrap();
        io.advance(Duration::from_millis(100));
        assert_eq!(l.wake(busy(), &mut io).unwrap(), Next::Wait(Duration::ZERO));
        io.advance(Duration::from_millis(100));
        assert_eq!(l.wake(Woken::default(), &mut io).unwrap(), Next::Finish);
        assert_eq!(l.ended(), Some(EndReason::RunEnded));
        l.stop(&mut io).unwrap();
    }

    #[test]
    fn an_observer_ends_when_the_root_is_gone_or_the_duration_passed() {
        let gone = std::env::temp_dir().join("tandem-logger-no-such-root");
        let (mut l, _) = observer("root", gone, None);
        let mut io = MemoryIo::at(0);
        l.start(&mut io).unwrap();
        assert_eq!(l.wake(Woken::default(), &mut io).unwrap(), Next::Finish);
        assert_eq!(l.ended(), Some(EndReason::RootGone));
        l.stop(&mut io).unwrap();

        let (mut l, _) = observer(
            "duration",
            std::env::temp_dir(),
            Some(Duration::from_secs(2)),
        );
        l.start(&mut io).unwrap();
        io.advance(Duration::from_secs(1));
        assert_eq!(
            l.wake(Woken::default(), &mut io).unwrap(),
            Next::Wait(IDLE_POLL)
        );
        io.advance(Duration::from_secs(1));
        assert_eq!(l.wake(Woken::default(), &mut io).unwrap(), Next::Finish);
        assert_eq!(l.ended(), Some(EndReason::Duration));
        l.stop(&mut io).unwrap();
    }

    #[test]
    fn the_status_comes_at_most_every_100_ms() {
        use std::cell::RefCell;
        use std::rc::Rc;
        let seen = Rc::new(RefCell::new(Vec::new()));
        let (l, path) = logger("status");
        let log = Rc::clone(&seen);
        let opts = Observe {
            name: "recordstatus".into(),
            root: std::env::temp_dir(),
            duration: None,
            status: Some(Box::new(move |s: &RecordStatus| log.borrow_mut().push(*s))),
        };
        let mut l = Logger::observer(l.rec.unwrap(), path, opts);
        let mut io = MemoryIo::at(0);
        l.start(&mut io).unwrap();
        for k in 0..250 {
            l.input(Msg::State(&state(k)), &mut io).unwrap();
            l.wake(busy(), &mut io).unwrap();
            io.advance(Duration::from_millis(1));
        }
        assert_eq!(seen.borrow().len(), 3); // at 0, 100 and 200 ms
        l.stop(&mut io).unwrap();
        let seen = seen.borrow();
        let last = seen.last().unwrap();
        assert_eq!(seen.len(), 4, "and once at the end");
        assert!(seen[..3].iter().all(|s| !s.done) && last.done);
        // The states, the scene, the transforms every other state; on three channels.
        assert_eq!(
            (last.messages, last.topics, last.dropped),
            (250 + 1 + 125, 3, 0)
        );
        assert!(last.bytes > 0);
        assert!((last.seconds - 0.25).abs() < 1e-9);
    }
}
