//! The bridge as a process of the run: the runtime gives it what every process has
//! (ready, heartbeats, real-time setup, the stop); its start opens the Zenoh session and
//! starts the threads that carry the samples ([`crate::threads`]), its wakes watch them.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::anyhow;
use tandem_bus::Run;
use tandem_deploy::{Deploy, Host};
use tandem_messages::protocol::HEARTBEAT_INTERVAL;
use tandem_messages::Role;
use tandem_runtime::{Io, IoError, Msg, Next, Priority, Process, Spec, Woken};
use zenoh::liveliness::LivelinessToken;
use zenoh::{Session, Wait};

use crate::threads::{
    declare_publishers, inbound, join_threads, lane, open_session, resender, Checks, Measured,
    Outgoing,
};
use crate::{wire, Plan, Recent, Stall, Verdict, Writing};

/// Real time: the bridge's SCHED_FIFO priority, between the controllers' (70) and the
/// plant's (80): it carries their messages, and a bridge preempted by them delays both.
pub const PRIORITY: i32 = 75;

/// A thread's end: its name and how it ended.
type Done = (String, anyhow::Result<()>);

/// Why the bridge stopped before the run's end.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// A port of its own (the events).
    #[error(transparent)]
    Io(#[from] IoError),
    /// The session, its publishers or a thread could not start.
    #[error("{0:#}")]
    Start(anyhow::Error),
    /// A write to the wire has been blocked past the limit ([`Stall`]): the bridge ends
    /// so that its supervisor restarts it with a new session.
    #[error(
        "a write to the wire has been blocked for {:.1} s, past {:.1} s (twice Zenoh's lease): \
         the link is wedged (docs/DEPLOY.md); ending so that the bridge restarts",
        blocked.as_secs_f64(),
        limit.as_secs_f64()
    )]
    Wedged {
        /// How long the write has been blocked.
        blocked: Duration,
        /// The limit.
        limit: Duration,
    },
    /// A thread failed.
    #[error("bridge thread {name}: {error:#}")]
    Thread {
        /// The thread.
        name: String,
        /// Its error.
        error: anyhow::Error,
    },
}

/// The bridge of one host.
pub struct Bridge {
    run: Run,
    plan: Plan,
    deploy: Deploy,
    host: Host,
    /// Given to the inbound thread at the start.
    measured: Option<(Measured, Checks)>,
    /// The threads' stop flag, set at the stop.
    stop: Arc<AtomicBool>,
    done: Option<mpsc::Receiver<Done>>,
    /// The outgoing side, watched for a wedged write with `stall` (set at the start).
    out: Option<(Arc<Outgoing>, Stall)>,
    /// Held while the bridge runs: the peers send their recent samples when it appears.
    _alive: Option<(Session, LivelinessToken)>,
}

impl Bridge {
    /// The bridge of `host` in `run`, forwarding as `plan` says what passes `checks`;
    /// `measured` is where its hop latencies go.
    pub(crate) fn new(
        run: Run,
        plan: Plan,
        (deploy, host): (Deploy, Host),
        m: (Measured, Checks),
    ) -> Self {
        Self {
            run,
            plan,
            deploy,
            host,
            measured: Some(m),
            stop: Arc::new(AtomicBool::new(false)),
            done: None,
            out: None,
            _alive: None,
        }
    }

    /// The outgoing topics, as their service names.
    fn outgoing(&self) -> Vec<&'static str> {
        let lanes = self.plan.lanes.iter();
        lanes
            .flat_map(|l| l.topics.iter().map(|t| t.name()))
            .collect()
    }

    /// Starts the inbound thread and the lanes, and waits until their ports are open.
    fn start_threads(
        &mut self,
        session: &Session,
        out: &Arc<Outgoing>,
        done: &mpsc::Sender<Done>,
    ) -> anyhow::Result<()> {
        let (ready_tx, ready_rx) = mpsc::channel();
        let (measured, checks) = self.measured.take().ok_or(anyhow!("started twice"))?;
        let (run, plan, stop) = (self.run.clone(), self.plan.clone(), &self.stop);
        let zenoh = (self.deploy.name.clone(), session.clone());
        let (m, st, r) = (
            (measured, checks, Arc::clone(out)),
            Arc::clone(stop),
            ready_tx.clone(),
        );
        spawn(done, "inbound".into(), move || {
            inbound(run, plan, zenoh, m, st, r)
        })?;
        for l in self.plan.lanes.clone() {
            let (run, o, st) = (self.run.clone(), Arc::clone(out), Arc::clone(stop));
            let r = ready_tx.clone();
            spawn(done, format!("lane {}", l.listen), move || {
                lane(run, l, o, st, r)
            })?;
        }
        for _ in 0..=self.plan.lanes.len() {
            ready_rx
                .recv()
                .map_err(|_| anyhow!("a bridge thread ended while starting"))??;
        }
        Ok(())
    }

    fn start_all(&mut self) -> anyhow::Result<()> {
        let (session, lease) = open_session(&self.host)?;
        let publishers = declare_publishers(&session, &self.plan, &self.deploy.name)?;
        let out = Arc::new(Outgoing {
            wire: Mutex::new((publishers, Recent::default())),
            resent: AtomicU64::new(0),
            writing: Writing::default(),
        });
        let (done_tx, done_rx) = mpsc::channel::<Done>();
        self.start_threads(&session, &out, &done_tx)?;
        // Our subscribers exist: now the peers may send us their recent samples.
        let token = session
            .liveliness()
            .declare_token(wire::alive(&self.deploy.name, &self.host.name))
            .wait()
            .map_err(|e| anyhow!("zenoh liveliness token: {e}"))?;
        let (s, d, p) = (
            session.clone(),
            self.deploy.name.clone(),
            self.plan.peers.clone(),
        );
        let (o, st) = (Arc::clone(&out), Arc::clone(&self.stop));
        spawn(&done_tx, "resender".into(), move || {
            resender(s, d, p, o, st)
        })?;
        self.done = Some(done_rx);
        self.out = Some((out, Stall::after_lease(lease)));
        self._alive = Some((session, token));
        Ok(())
    }

    /// Fails if a write is wedged. The session is then left as it is: dropping it would
    /// undeclare the token over the wedged link and block the bridge's end.
    fn check_writing(&mut self) -> Result<(), BridgeError> {
        let Some((out, stall)) = &self.out else {
            return Ok(());
        };
        match stall.step(tandem_bus::now_ns(), out.writing.since()) {
            Verdict::Flowing => Ok(()),
            Verdict::Wedged { blocked } => {
                let limit = stall.limit();
                std::mem::forget(self._alive.take());
                Err(BridgeError::Wedged { blocked, limit })
            }
        }
    }
}

/// Starts thread `name`, which tells `done` how it ended.
fn spawn(
    done: &mpsc::Sender<Done>,
    name: String,
    f: impl FnOnce() -> anyhow::Result<()> + Send + 'static,
) -> anyhow::Result<()> {
    let done = done.clone();
    std::thread::Builder::new()
        .name(name.clone())
        .spawn(move || {
            let r = f();
            let _ = done.send((name, r));
        })
        .map(|_| ())
        .map_err(|e| anyhow!("starting a bridge thread: {e}"))
}

impl Process for Bridge {
    type Error = BridgeError;

    fn spec(&self) -> Spec {
        // No input of its own: its threads have the ports. It sleeps between heartbeats.
        Spec {
            role: Role::Bridge,
            inputs: Vec::new(),
            outputs: Vec::new(),
            priority: Priority::Fifo(PRIORITY),
        }
    }

    fn start(&mut self, _io: &mut dyn Io) -> Result<Next, BridgeError> {
        self.start_all().map_err(BridgeError::Start)?;
        let incoming: Vec<&str> = self.plan.incoming.iter().map(|(t, _)| t.name()).collect();
        eprintln!(
            "host {} to {}: out {}; in {}",
            self.plan.host,
            self.plan.peers.join(", "),
            self.outgoing().join(", "),
            incoming.join(", ")
        );
        Ok(Next::Wait(HEARTBEAT_INTERVAL))
    }

    fn ready_text(&self) -> String {
        format!("host {}: out {}", self.plan.host, self.outgoing().join(" "))
    }

    fn input(&mut self, _msg: Msg<'_>, _io: &mut dyn Io) -> Result<(), BridgeError> {
        Ok(())
    }

    /// A wedged write or a thread that failed fails the bridge; when every thread has
    /// ended, it finishes.
    fn wake(&mut self, _woken: Woken, _io: &mut dyn Io) -> Result<Next, BridgeError> {
        self.check_writing()?;
        let Some(done) = &self.done else {
            return Ok(Next::Finish);
        };
        loop {
            match done.try_recv() {
                Ok((name, Err(error))) => return Err(BridgeError::Thread { name, error }),
                Ok((_, Ok(()))) => {}
                Err(TryRecvError::Empty) => return Ok(Next::Wait(HEARTBEAT_INTERVAL)),
                Err(TryRecvError::Disconnected) => return Ok(Next::Finish),
            }
        }
    }

    /// The threads see the flag within a stop check and end (the inbound one writes the
    /// report); their errors are told, not returned (the run is over).
    fn stop(&mut self, _io: &mut dyn Io) -> Result<(), BridgeError> {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(done) = self.done.take() {
            join_threads(&done);
        }
        Ok(())
    }
}
