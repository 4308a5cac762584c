//! `tandem bridge`: the bridge process of one host (started by `tandem launch --deploy`).
//! Wiring only: the decisions are [`Plan`], [`Dedup`], [`Recent`] and [`wire`].
//!
//! Threads, each blocked until there is work (no polling):
//! - one per [`crate::Lane`]: waits on a wake service, drains its topics' inboxes, puts
//!   every sample on the wire and keeps it in [`Recent`];
//! - the inbound one: waits on the Zenoh subscriber, drops duplicates, republishes each
//!   sample with its header and wakes the local consumers;
//! - the resender: waits on the peers' liveliness, sends the recent samples to a peer that
//!   (re)appears;
//! - the main thread: ready, heartbeats, the stop flag;
//! - Zenoh's one thread ([`crate::session::ZENOH_RUNTIME`]): reads the sockets. A lane
//!   writes its samples to the socket itself (Zenoh's low-latency transport).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{anyhow, Context, Result};
use tandem_bus::{Bus, Inbox, Outbox, Run, Topic, TopicId, Visit, EVENTS};
use tandem_deploy::{Deploy, Host};
use tandem_messages::protocol::HEARTBEAT_INTERVAL;
use tandem_messages::{EventKind, Payload, ProcessEvent, Role};
use tandem_missions::Mission;
use tandem_runtime::rt::{self, stop_flag, stopping};
use tandem_runtime::{Mode, RunArgs, Topology};
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, SampleKind};
use zenoh::{Session, Wait};

use crate::{wire, Dedup, Hops, Lane, Plan, Recent};
use tandem_runfiles::BridgeReport;

/// `tandem bridge`.
#[derive(clap::Args)]
pub struct Args {
    /// The run's arguments, as every process of it gets them.
    #[command(flatten)]
    pub run: RunArgs,
    /// The deployment file (which host runs what, the Zenoh endpoints).
    #[arg(long, value_name = "FILE")]
    pub deploy: PathBuf,
    /// This host's name in the deployment.
    #[arg(long, value_name = "NAME")]
    pub host: String,
    /// Where to write what it measured when it stops (`bridge.json`).
    #[arg(long, value_name = "FILE")]
    pub stats: Option<PathBuf>,
}

/// Real time: the bridge's SCHED_FIFO priority, between the controllers' (70) and the
/// plant's (80): it carries their messages, and a bridge preempted by them delays both.
pub const PRIORITY: i32 = 75;

/// How long a blocked thread waits before it looks at the stop flag.
const STOP_CHECK: Duration = Duration::from_millis(100);

/// Opens a lane's inbox of a topic (leaving out what this bridge republished).
struct OpenDrain<'a>(&'a Bus);

impl Visit for OpenDrain<'_> {
    type Out = Result<Box<dyn Drain>, tandem_bus::InboxError>;
    fn visit<T: Payload>(self, topic: Topic<T>) -> Self::Out {
        Ok(Box::new(self.0.inbox_of_others(&topic)?))
    }
}

/// Opens the republishing outbox of an incoming topic, waking its local consumers.
struct OpenRepublish<'a>(&'a Bus, &'a [Role]);

impl Visit for OpenRepublish<'_> {
    type Out = Result<Box<dyn Republish>, tandem_bus::OutboxError>;
    fn visit<T: Payload>(self, topic: Topic<T>) -> Self::Out {
        Ok(Box::new(self.0.outbox(&topic, self.1)?))
    }
}

/// The outgoing side shared by the lanes and the resender: a publisher per topic and
/// the recent samples, under one lock so that a resend and a send never interleave.
struct Outgoing {
    wire: Mutex<(Vec<(TopicId, Publisher<'static>)>, Recent)>,
    /// Samples sent again to peers that (re)appeared.
    resent: AtomicU64,
}

impl Outgoing {
    fn send(&self, topic: TopicId, bytes: &[u8]) -> Result<()> {
        let mut g = self
            .wire
            .lock()
            .map_err(|_| anyhow!("a bridge thread died"))?;
        let (publishers, recent) = &mut *g;
        if let Some((_, p)) = publishers.iter().find(|(t, _)| *t == topic) {
            p.put(bytes).wait().map_err(|e| anyhow!("zenoh put: {e}"))?;
        }
        recent.keep(topic, bytes);
        Ok(())
    }

    fn resend(&self) -> Result<usize> {
        let g = self
            .wire
            .lock()
            .map_err(|_| anyhow!("a bridge thread died"))?;
        let (publishers, recent) = &*g;
        let mut n = 0;
        let mut failed = None;
        recent.each(|topic, bytes| {
            if let Some((_, p)) = publishers.iter().find(|(t, _)| *t == topic) {
                match p.put(bytes).wait() {
                    Ok(()) => n += 1,
                    Err(e) => failed = Some(e),
                }
            }
        });
        self.resent.fetch_add(n as u64, Ordering::Relaxed);
        match failed {
            Some(e) => Err(anyhow!("zenoh put: {e}")),
            None => Ok(n),
        }
    }
}

/// The Zenoh session of `host` ([`crate::session::config_of`]).
fn open_session(host: &Host) -> Result<Session> {
    zenoh::open(crate::session::config_of(host)?)
        .wait()
        .map_err(|e| anyhow!("opening the zenoh session of host {}: {e}", host.name))
}

/// Draining an inbox into the wire.
trait Drain {
    fn drain_into(&self, topic: TopicId, out: &Outgoing) -> Result<()>;
}

impl<T: Payload> Drain for Inbox<T> {
    fn drain_into(&self, topic: TopicId, out: &Outgoing) -> Result<()> {
        let mut result = Ok(());
        self.drain(|v| {
            if result.is_ok() && crosses(topic, v) {
                result = out.send(topic, wire::encode(v));
            }
        })?;
        result
    }
}

/// Whether a sample of `topic` crosses (heartbeats stay).
fn crosses<T: Payload>(topic: TopicId, v: &T) -> bool {
    if topic != TopicId::Events {
        return true;
    }
    let bytes = wire::encode(v);
    wire::decode::<ProcessEvent>(bytes).is_none_or(|e| wire::crosses(&e))
}

/// A lane: woken with `lane.listen`, drains its topics onto the wire.
fn lane(
    run: Run,
    lane: Lane,
    out: Arc<Outgoing>,
    stop: Arc<AtomicBool>,
    ready: mpsc::Sender<Result<()>>,
) -> Result<()> {
    let setup = || -> Result<_> {
        let bus = Bus::join(&run, &Role::Bridge)?;
        let wake = bus.wake_of(&lane.listen)?;
        let inboxes = lane
            .topics
            .iter()
            .map(|&t| t.visit(OpenDrain(&bus)).map(|i| (t, i)))
            .collect::<Result<Vec<_>, _>>()?;
        Ok((bus, wake, inboxes))
    };
    let (_bus, wake, inboxes) = match setup() {
        Ok(v) => {
            let _ = ready.send(Ok(()));
            v
        }
        Err(e) => {
            let _ = ready.send(Err(anyhow!("lane {}: {e:#}", lane.listen)));
            return Err(e);
        }
    };
    while !stopping(&stop) {
        for (t, i) in &inboxes {
            i.drain_into(*t, &out)?;
        }
        wake.wait(STOP_CHECK)?;
    }
    Ok(())
}

/// A sample republished: its sender's stamp and its robot, if any (None: a duplicate).
type Forwarded = Option<(u64, Option<u32>)>;

/// One incoming topic's publisher, any type.
trait Republish {
    fn republish(&mut self, bytes: &[u8], dedup: &mut Dedup, topic: TopicId) -> Result<Forwarded>;
    /// Gives the history to local subscribers that joined since the last republish.
    fn refresh(&self) -> Result<()>;
}

impl<T: Payload> Republish for Outbox<T> {
    fn republish(&mut self, bytes: &[u8], dedup: &mut Dedup, topic: TopicId) -> Result<Forwarded> {
        let Some(v) = wire::decode::<T>(bytes) else {
            eprintln!(
                "dropped a sample of {} of {} bytes",
                topic.name(),
                bytes.len()
            );
            return Ok(None);
        };
        let h = v.header();
        if !dedup.fresh(topic, h.epoch, h.seq) {
            return Ok(None);
        }
        self.forward(&v)?;
        Ok(Some((h.stamp_ns, v.robot())))
    }

    fn refresh(&self) -> Result<()> {
        Ok(Outbox::refresh(self)?)
    }
}

/// What the inbound side measures, and where it writes it when the bridge stops.
struct Measured {
    streams: Vec<Hops>,
    duplicates: u64,
    file: Option<PathBuf>,
    host: String,
}

impl Measured {
    fn record(&mut self, topic: TopicId, forwarded: Forwarded) {
        let Some((sent, robot)) = forwarded else {
            self.duplicates += 1;
            return;
        };
        let now = tandem_bus::now_ns();
        if let Some(h) = self
            .streams
            .iter_mut()
            .find(|h| h.topic == topic && (h.robot.is_none() || h.robot == robot))
        {
            h.record(sent, now);
        }
    }

    fn write(&self, out: &Outgoing) -> Result<()> {
        let Some(path) = &self.file else {
            return Ok(());
        };
        let report = BridgeReport {
            host: self.host.clone(),
            streams: self.streams.iter().map(Hops::report).collect(),
            duplicates_dropped: self.duplicates,
            resent: out.resent.load(Ordering::Relaxed),
        };
        tandem_runfiles::write(path, &report)?;
        Ok(())
    }
}

/// The streams measured of `plan.incoming`: per remote robot for commands and requests.
fn streams(plan: &Plan, topology: &Topology, deploy: &Deploy, mission: &Mission) -> Vec<Hops> {
    let remote: Vec<usize> = topology
        .controllers()
        .filter(|c| deploy.host_of(c).is_some_and(|h| h.name != plan.host))
        .flat_map(|c| topology.robots_of(c))
        .collect();
    let mut v = Vec::new();
    for (t, _) in &plan.incoming {
        let name = t.name().strip_prefix("tandem/").unwrap_or(t.name());
        if matches!(t, TopicId::Command | TopicId::Request) {
            let short = name.rsplit('/').next().unwrap_or(name);
            for &r in &remote {
                let robot = &mission.robots[r].name;
                v.push(Hops::new(format!("{short}.{robot}"), *t, Some(r as u32)));
            }
        } else if *t != TopicId::Events {
            v.push(Hops::new(name, *t, None));
        }
    }
    v
}

/// The inbound side: every sample of the peers, republished here.
fn inbound(
    run: Run,
    plan: Plan,
    (deploy, session): (String, Session),
    (mut measured, out): (Measured, Arc<Outgoing>),
    stop: Arc<AtomicBool>,
    ready: mpsc::Sender<Result<()>>,
) -> Result<()> {
    let setup = || -> Result<_> {
        let bus = Bus::join(&run, &Role::Bridge)?;
        let mut outs: Vec<(TopicId, Box<dyn Republish>)> = Vec::new();
        for (t, wakes) in &plan.incoming {
            outs.push((*t, t.visit(OpenRepublish(&bus, wakes))?));
        }
        let subs = plan
            .peers
            .iter()
            .map(|p| {
                session
                    .declare_subscriber(wire::from_host(&deploy, p))
                    .allowed_origin(Locality::Remote)
                    .wait()
                    .map(|s| (p.clone(), s))
                    .map_err(|e| anyhow!("zenoh subscriber: {e}"))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok((bus, outs, subs))
    };
    let (_bus, mut outs, subs) = match setup() {
        Ok(v) => {
            let _ = ready.send(Ok(()));
            v
        }
        Err(e) => {
            let _ = ready.send(Err(anyhow!("inbound: {e:#}")));
            return Err(e);
        }
    };
    let mut dedup = Dedup::default();
    // One subscriber per peer; with one peer (the usual case) this blocks on it alone.
    let wait = STOP_CHECK / u32::try_from(subs.len().max(1)).unwrap_or(1);
    while !stopping(&stop) {
        for (peer, sub) in &subs {
            let Some(sample) = sub
                .recv_timeout(wait)
                .map_err(|e| anyhow!("zenoh receive: {e}"))?
            else {
                // Idle: a consumer that subscribed since (one that started after the
                // plant's first state crossed) gets what it missed, as every process's
                // loop gives it.
                for (_, o) in &outs {
                    o.refresh()?;
                }
                continue;
            };
            let key = sample.key_expr().as_str();
            let Some(topic) = wire::topic_of(&deploy, peer, key) else {
                continue;
            };
            let bytes = sample.payload().to_bytes();
            if let Some((_, o)) = outs.iter_mut().find(|(t, _)| *t == topic) {
                let forwarded = o.republish(&bytes, &mut dedup, topic)?;
                measured.record(topic, forwarded);
            }
        }
    }
    measured.write(&out)
}

/// Sends the recent samples again to every peer bridge that (re)appears.
fn resender(
    session: Session,
    deploy: String,
    peers: Vec<String>,
    out: Arc<Outgoing>,
    stop: Arc<AtomicBool>,
) -> Result<()> {
    let sub = session
        .liveliness()
        .declare_subscriber(format!("tandem/{deploy}/alive/*"))
        .history(true)
        .wait()
        .map_err(|e| anyhow!("zenoh liveliness subscriber: {e}"))?;
    while !stopping(&stop) {
        let Some(s) = sub
            .recv_timeout(STOP_CHECK)
            .map_err(|e| anyhow!("zenoh liveliness: {e}"))?
        else {
            continue;
        };
        let key = s.key_expr().as_str();
        let Some(host) = wire::alive_host(&deploy, key) else {
            continue;
        };
        if !peers.iter().any(|p| p == host) {
            continue;
        }
        if s.kind() == SampleKind::Put {
            let n = out.resend()?;
            eprintln!("peer {host} is up: sent it the {n} most recent samples again");
        } else {
            eprintln!("peer {host} is gone");
        }
    }
    Ok(())
}

/// A Zenoh publisher for every outgoing topic: reliable (TCP, blocking when congested
/// rather than dropping), express (sent at once, not batched), to other sessions only.
fn declare_publishers(
    session: &Session,
    plan: &Plan,
    deploy: &str,
) -> Result<Vec<(TopicId, Publisher<'static>)>> {
    let mut publishers = Vec::new();
    for l in &plan.lanes {
        for &t in &l.topics {
            let p = session
                .declare_publisher(wire::key(deploy, &plan.host, t))
                .congestion_control(CongestionControl::Block)
                .express(true)
                .allowed_destination(Locality::Remote)
                .wait()
                .map_err(|e| anyhow!("zenoh publisher: {e}"))?;
            publishers.push((t, p));
        }
    }
    Ok(publishers)
}

/// Loads the run, the deployment and this host's plan, then bridges until stopped.
pub fn run(args: Args) -> Result<ExitCode> {
    // Still the only thread: Zenoh's runtimes start with the session.
    crate::session::use_one_zenoh_thread();
    let stop = stop_flag()?;
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let deploy = Deploy::load(&args.deploy)?;
    let topology = Topology::of(&mission);
    let plan = Plan::of(&topology, &deploy, &args.host)?;
    let host = deploy
        .host(&args.host)
        .context("checked by the plan")?
        .clone();
    if args.run.mode == Mode::Realtime {
        // Before any thread starts (Zenoh's too): threads inherit the policy.
        for w in rt::realtime_setup(PRIORITY) {
            eprintln!("warning: {w}");
        }
    }
    let session = open_session(&host)?;
    let publishers = declare_publishers(&session, &plan, &deploy.name)?;
    let out = Arc::new(Outgoing {
        wire: Mutex::new((publishers, Recent::default())),
        resent: AtomicU64::new(0),
    });
    let measured = Measured {
        streams: streams(&plan, &topology, &deploy, &mission),
        duplicates: 0,
        file: args.stats.clone(),
        host: host.name.clone(),
    };
    let run = args.run.run();
    let (ready_tx, ready_rx) = mpsc::channel();
    let (done_tx, done_rx) = mpsc::channel::<(String, Result<()>)>();
    let spawn = |name: String, f: Box<dyn FnOnce() -> Result<()> + Send>| {
        let done = done_tx.clone();
        std::thread::Builder::new()
            .name(name.clone())
            .spawn(move || {
                let r = f();
                let _ = done.send((name, r));
            })
            .map(|_| ())
    };
    {
        let (run, plan, st, r) = (
            run.clone(),
            plan.clone(),
            Arc::clone(&stop),
            ready_tx.clone(),
        );
        let zenoh = (deploy.name.clone(), session.clone());
        let m = (measured, Arc::clone(&out));
        spawn(
            "inbound".into(),
            Box::new(move || inbound(run, plan, zenoh, m, st, r)),
        )?;
    }
    for l in plan.lanes.clone() {
        let (run, o, st, r) = (
            run.clone(),
            Arc::clone(&out),
            Arc::clone(&stop),
            ready_tx.clone(),
        );
        spawn(
            format!("lane {}", l.listen),
            Box::new(move || lane(run, l, o, st, r)),
        )?;
    }
    // The inbound thread and the lanes tell when their ports are open.
    for _ in 0..=plan.lanes.len() {
        ready_rx
            .recv()
            .map_err(|_| anyhow!("a bridge thread ended while starting"))??;
    }
    // Our subscribers exist: now the peers may send us their recent samples.
    let _token = session
        .liveliness()
        .declare_token(wire::alive(&deploy.name, &host.name))
        .wait()
        .map_err(|e| anyhow!("zenoh liveliness token: {e}"))?;
    {
        let (s, d, p, o, st) = (
            session.clone(),
            deploy.name.clone(),
            plan.peers.clone(),
            Arc::clone(&out),
            Arc::clone(&stop),
        );
        spawn(
            "resender".into(),
            Box::new(move || resender(s, d, p, o, st)),
        )?;
    }
    drop(done_tx);
    let code = supervise_threads(&run, &plan, &stop, &done_rx)?;
    join_threads(&done_rx);
    Ok(code)
}

/// After the stop: the threads see the flag within [`STOP_CHECK`] and end (the inbound
/// one writes the report); their errors are told, not returned (the run is over).
fn join_threads(done: &mpsc::Receiver<(String, Result<()>)>) {
    let deadline = std::time::Instant::now() + 5 * STOP_CHECK;
    while let Some(left) = deadline.checked_duration_since(std::time::Instant::now()) {
        match done.recv_timeout(left) {
            Ok((name, Err(e))) => eprintln!("bridge thread {name}: {e:#}"),
            Ok((_, Ok(()))) => {}
            Err(_) => break,
        }
    }
}

/// The main thread: ready, heartbeats until the stop flag or a thread's end (an error).
fn supervise_threads(
    run: &Run,
    plan: &Plan,
    stop: &AtomicBool,
    done: &mpsc::Receiver<(String, Result<()>)>,
) -> Result<ExitCode> {
    let bus = Bus::join(run, &Role::Bridge)?;
    let mut events = bus.outbox(&EVENTS, &[Role::Supervisor])?;
    let me = Role::Bridge.to_string();
    let lanes: Vec<String> = plan
        .lanes
        .iter()
        .flat_map(|l| l.topics.iter().map(|t| t.name()))
        .map(String::from)
        .collect();
    let text = format!("host {}: out {}", plan.host, lanes.join(" "));
    events.send(ProcessEvent::new(EventKind::Ready, &me, &text))?;
    eprintln!(
        "host {} to {}: out {}; in {}",
        plan.host,
        plan.peers.join(", "),
        lanes.join(", "),
        plan.incoming
            .iter()
            .map(|(t, _)| t.name())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let beat = ProcessEvent::new(EventKind::Heartbeat, &me, "");
    while !stopping(stop) {
        match done.recv_timeout(HEARTBEAT_INTERVAL) {
            Ok((name, Err(e))) => return Err(e.context(format!("bridge thread {name}"))),
            Ok((_, Ok(()))) | Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        events.send(beat)?;
    }
    Ok(ExitCode::SUCCESS)
}
