//! The bridge's threads, each blocked until there is work (no polling):
//! - one per [`crate::Lane`]: waits on a wake service, drains its topics' inboxes, puts
//!   every sample on the wire and keeps it in [`Recent`];
//! - the inbound one: waits on the Zenoh subscriber, drops duplicates, republishes each
//!   sample with its header and wakes the local consumers;
//! - the resender: waits on the peers' liveliness, sends the recent samples to a peer that
//!   (re)appears;
//! - Zenoh's one thread ([`crate::session::ZENOH_RUNTIME`]): reads the sockets. A lane
//!   writes its samples to the socket itself (Zenoh's low-latency transport).
//!
//! The main thread is the bridge's [`crate::node::Bridge`] process.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{anyhow, Result};
use tandem_bus::{Bus, Inbox, Outbox, Run, Topic, TopicId, Visit};
use tandem_deploy::{Deploy, Host};
use tandem_messages::{payload_fits, Misfit, Payload, Role, Sizes};
use tandem_missions::Mission;
use tandem_runfiles::BridgeReport;
use tandem_runtime::rt::stopping;
use tandem_runtime::Topology;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, SampleKind};
use zenoh::{Session, Wait};

use crate::{wire, Dedup, Hops, Lane, Origin, Plan, Recent, Writing};

/// How long a blocked thread waits before it looks at the stop flag.
pub(crate) const STOP_CHECK: Duration = Duration::from_millis(100);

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
pub(crate) struct Outgoing {
    pub(crate) wire: Mutex<(Vec<(TopicId, Publisher<'static>)>, Recent)>,
    /// Samples sent again to peers that (re)appeared.
    pub(crate) resent: AtomicU64,
    /// The put in progress, watched for a wedge ([`crate::Stall`]).
    pub(crate) writing: Writing,
}

impl Outgoing {
    fn send(&self, topic: TopicId, bytes: &[u8]) -> Result<()> {
        let mut g = self
            .wire
            .lock()
            .map_err(|_| anyhow!("a bridge thread died"))?;
        let (publishers, recent) = &mut *g;
        if let Some((_, p)) = publishers.iter().find(|(t, _)| *t == topic) {
            self.put(p, bytes)?;
        }
        recent.keep(topic, bytes);
        Ok(())
    }

    /// One put, watched while it is in progress.
    fn put(&self, p: &Publisher<'static>, bytes: &[u8]) -> Result<()> {
        self.writing.begin(tandem_bus::now_ns());
        let r = p.put(bytes).wait();
        self.writing.end();
        r.map_err(|e| anyhow!("zenoh put: {e}"))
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
                match self.put(p, bytes) {
                    Ok(()) => n += 1,
                    Err(e) => failed = Some(e),
                }
            }
        });
        self.resent.fetch_add(n as u64, Ordering::Relaxed);
        match failed {
            Some(e) => Err(e),
            None => Ok(n),
        }
    }
}

/// The Zenoh session of `host` ([`crate::session::config_of`]) and its lease.
pub(crate) fn open_session(host: &Host) -> Result<(Session, Duration)> {
    let config = crate::session::config_of(host)?;
    let lease = crate::session::lease_of(&config);
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| anyhow!("opening the zenoh session of host {}: {e}", host.name))?;
    Ok((session, lease))
}

/// Draining an inbox into the wire, each sample encoded in `buf` (reused).
trait Drain {
    fn drain_into(&self, topic: TopicId, out: &Outgoing, buf: &mut Vec<u8>) -> Result<()>;
}

impl<T: Payload> Drain for Inbox<T> {
    fn drain_into(&self, topic: TopicId, out: &Outgoing, buf: &mut Vec<u8>) -> Result<()> {
        let mut result = Ok(());
        self.drain(|v| {
            if result.is_ok() && crosses(topic, v) {
                wire::encode_into(v, buf);
                result = out.send(topic, buf);
            }
        })?;
        result
    }
}

/// Whether a sample of `topic` crosses (heartbeats stay).
fn crosses<T: Payload>(topic: TopicId, v: &T) -> bool {
    topic != TopicId::Events || wire::as_event(v).is_none_or(|e| wire::crosses(&e))
}

/// A lane: woken with `lane.listen`, drains its topics onto the wire.
pub(crate) fn lane(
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
    let mut buf = Vec::new();
    while !stopping(&stop) {
        for (t, i) in &inboxes {
            i.drain_into(*t, &out, &mut buf)?;
        }
        wake.wait(STOP_CHECK)?;
    }
    Ok(())
}

/// What became of a sample that came in.
enum Republished {
    /// Republished: its sender's stamp and its robot, if any.
    Forwarded(u64, Option<u32>),
    /// Delivered before.
    Duplicate,
    /// Dropped: it cannot be of this run ([`tandem_messages::fit`]).
    Misfit(Misfit),
    /// Dropped: its sender's host does not run what it is about ([`Origin`]).
    NotTheirs,
}

/// What a sample that came in must pass: the run's sizes, and what each peer host may send.
pub(crate) struct Checks {
    pub(crate) sizes: Sizes,
    pub(crate) origins: Vec<Origin>,
}

/// One incoming topic's publisher, any type.
trait Republish {
    /// Republishes a sample of `topic` that fits `sizes` (at the wall clock's now) and
    /// that its sender's host may send (`origin`).
    fn republish(
        &mut self,
        bytes: &[u8],
        checks: (&mut Dedup, &Sizes, &Origin),
        topic: TopicId,
    ) -> Result<Republished>;
    /// Gives the history to local subscribers that joined since the last republish.
    fn refresh(&self) -> Result<()>;
}

impl<T: Payload> Republish for Outbox<T> {
    fn republish(
        &mut self,
        bytes: &[u8],
        (dedup, sizes, origin): (&mut Dedup, &Sizes, &Origin),
        topic: TopicId,
    ) -> Result<Republished> {
        let Some(v) = wire::decode::<T>(bytes) else {
            eprintln!(
                "dropped a sample of {} of {} bytes",
                topic.name(),
                bytes.len()
            );
            return Ok(Republished::Duplicate);
        };
        // Before the dedup: a forged epoch must not take a sender's place there either.
        if let Err(m) = payload_fits(&v, sizes, tandem_bus::wall_ns()) {
            return Ok(Republished::Misfit(m));
        }
        if !origin.admits(topic, v.robot(), v.controller()) {
            return Ok(Republished::NotTheirs);
        }
        let h = v.header();
        if !dedup.fresh(topic, h.epoch, h.seq) {
            return Ok(Republished::Duplicate);
        }
        self.forward(&v)?;
        Ok(Republished::Forwarded(h.stamp_ns, v.robot()))
    }

    fn refresh(&self) -> Result<()> {
        Ok(Outbox::refresh(self)?)
    }
}

/// What the inbound side measures, and where it writes it when the bridge stops.
pub(crate) struct Measured {
    pub(crate) streams: Vec<Hops>,
    pub(crate) duplicates: u64,
    /// Samples dropped because they cannot be of this run (a forged epoch or tick).
    pub(crate) misfits: u64,
    /// Samples dropped because their sender's host does not run what they are about.
    pub(crate) not_theirs: u64,
    pub(crate) file: Option<PathBuf>,
    pub(crate) host: String,
}

impl Measured {
    fn record(&mut self, topic: TopicId, what: Republished) {
        let (sent, robot) = match what {
            Republished::Forwarded(sent, robot) => (sent, robot),
            Republished::Duplicate => {
                self.duplicates += 1;
                return;
            }
            Republished::Misfit(m) => {
                if self.misfits == 0 {
                    eprintln!("dropped a sample of {} that cannot be of this run ({m}), and every such one after it (counted in bridge.json)", topic.name());
                }
                self.misfits += 1;
                return;
            }
            Republished::NotTheirs => {
                if self.not_theirs == 0 {
                    eprintln!("dropped a sample of {} about an arm or a controller its sender's host does not run, and every such one after it (counted in bridge.json)", topic.name());
                }
                self.not_theirs += 1;
                return;
            }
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
            misfits_dropped: self.misfits,
            not_theirs_dropped: self.not_theirs,
            resent: out.resent.load(Ordering::Relaxed),
        };
        tandem_runfiles::write(path, &report)?;
        Ok(())
    }
}

/// The streams measured of `plan.incoming`: per remote robot for commands and requests.
pub(crate) fn streams(
    plan: &Plan,
    topology: &Topology,
    deploy: &Deploy,
    mission: &Mission,
) -> Vec<Hops> {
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

/// Samples of the peers waiting for the inbound thread: a tick's worth of every topic of
/// 16 arms, many times over. When full, Zenoh's thread waits (no sample is dropped).
const INBOUND_QUEUE: usize = 1024;

/// The inbound side: every sample of the peers, republished here. A subscriber per peer
/// (the access control lets a host subscribe to its peers' keys only) feeds one queue, so
/// that no peer's silence delays another's samples.
pub(crate) fn inbound(
    run: Run,
    plan: Plan,
    (deploy, session): (String, Session),
    (mut measured, checks, out): (Measured, Checks, Arc<Outgoing>),
    stop: Arc<AtomicBool>,
    ready: mpsc::Sender<Result<()>>,
) -> Result<()> {
    let setup = || -> Result<_> {
        let bus = Bus::join(&run, &Role::Bridge)?;
        let mut outs: Vec<(TopicId, Box<dyn Republish>)> = Vec::new();
        for (t, wakes) in &plan.incoming {
            outs.push((*t, t.visit(OpenRepublish(&bus, wakes))?));
        }
        let (tx, rx) = mpsc::sync_channel(INBOUND_QUEUE);
        let subs = plan
            .peers
            .iter()
            .map(|p| {
                let tx = tx.clone();
                session
                    .declare_subscriber(wire::from_host(&deploy, p))
                    .allowed_origin(Locality::Remote)
                    .callback(move |s| {
                        let _ = tx.send(s);
                    })
                    .wait()
                    .map_err(|e| anyhow!("zenoh subscriber: {e}"))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok((bus, outs, (subs, rx)))
    };
    let (_bus, mut outs, (_subs, sub)) = match setup() {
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
    while !stopping(&stop) {
        let sample = match sub.recv_timeout(STOP_CHECK) {
            Ok(sample) => sample,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                // Idle: a consumer that subscribed since (one that started after the
                // plant's first state crossed) gets what it missed, as every process's
                // loop gives it.
                for (_, o) in &outs {
                    o.refresh()?;
                }
                continue;
            }
            // Every subscriber's callback is gone (the session closed under it): an error,
            // so that the bridge is restarted, rather than a loop that never waits.
            Err(mpsc::RecvTimeoutError::Disconnected) if !stopping(&stop) => {
                return Err(anyhow!("inbound: every Zenoh subscriber is gone"));
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        };
        // The key names its sender (the access control lets a host put only on its
        // own keys); a host that is not a peer has no say here.
        let Some((peer, topic)) = wire::host_and_topic(&deploy, sample.key_expr().as_str()) else {
            continue;
        };
        let Some(origin) = checks.origins.iter().find(|o| o.host == peer) else {
            continue;
        };
        if let Some((_, o)) = outs.iter_mut().find(|(t, _)| *t == topic) {
            let bytes = sample.payload().to_bytes();
            let what = o.republish(&bytes, (&mut dedup, &checks.sizes, origin), topic)?;
            measured.record(topic, what);
        }
    }
    measured.write(&out)
}

/// Sends the recent samples again to every peer bridge that (re)appears.
pub(crate) fn resender(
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
pub(crate) fn declare_publishers(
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

/// After the stop: the threads see the flag within [`STOP_CHECK`] and end (the inbound
/// one writes the report); their errors are told, not returned (the run is over).
pub(crate) fn join_threads(done: &mpsc::Receiver<(String, Result<()>)>) {
    let deadline = std::time::Instant::now() + 5 * STOP_CHECK;
    while let Some(left) = deadline.checked_duration_since(std::time::Instant::now()) {
        match done.recv_timeout(left) {
            Ok((name, Err(e))) => eprintln!("bridge thread {name}: {e:#}"),
            Ok((_, Ok(()))) => {}
            Err(_) => break,
        }
    }
}
