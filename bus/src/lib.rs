//! The iceoryx2 transport of a run: service names, the one set of limits, and the ports.
//!
//! Every process joins the run's [`Bus`] (its own node, under the run's prefix), then opens
//! [`Outbox`]es and [`Inbox`]es on [`Topic`]s. A process waits on its own [`Wake`] event
//! service; a publisher notifies the wake services of the processes that consume its topic.
//! The supervisor calls [`Bus::create_all`] before it starts any child and keeps the
//! services open: a child killed while creating a service can otherwise leave it unopenable.
#![warn(missing_docs)]

use std::marker::PhantomData;
use std::path::{Path as StdPath, PathBuf};
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::{Listener, ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::update_connections::{ConnectionFailure, UpdateConnections};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::port_factory::{
    event as event_factory, publish_subscribe as pubsub_factory,
};
use iceoryx2::service::service_name::ServiceNameError;

use tandem_messages::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, LoggerProgress, MissionPhase, Payload,
    PlantState, PlantTiming, ProcessEvent, Role,
};

mod admit;
mod forward;
use admit::Gate;
pub use admit::{parent_of, Admission, Standing};

/// Whose samples a process of `role` takes: a process of the run, only the run's (its
/// supervisor, known at the join, and the supervisor's children); an observer, anyone's.
fn admission_of(role: &Role) -> Admission {
    match role {
        Role::Supervisor => Admission::run_of(std::process::id()),
        Role::Observer(_) => Admission::ANYONE,
        _ => Admission::run_of(std::os::unix::process::parent_id()),
    }
}

/// A subscriber's buffer and the history it asks for when it connects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Depth {
    /// Samples it may hold unread.
    pub buffer: usize,
    /// Samples of each publisher's past it gets when it connects.
    pub history: usize,
}

impl Depth {
    /// The run's logger records everything, across its own restarts: it gets
    /// [`limits::RECORD_DEPTH`]. Everyone else the last [`limits::HISTORY`] samples: a
    /// restarted controller or coordinator acts on the present, never on old ticks.
    pub fn of(role: &Role) -> Self {
        match role {
            Role::Logger => Depth {
                buffer: limits::RECORD_DEPTH,
                history: limits::RECORD_DEPTH,
            },
            _ => Depth {
                buffer: limits::BUFFER,
                history: limits::HISTORY,
            },
        }
    }
}

/// Samples a publisher preallocates, given iceoryx2's worst case (every subscriber with the
/// deepest buffer): only [`limits::DEEP_SUBSCRIBERS`] buffers are deep, the others hold at
/// most [`limits::BUFFER`]. A quarter of the worst case's shared memory.
pub fn preallocated(worst_case: usize) -> usize {
    let shallow = limits::MAX_SUBSCRIBERS - limits::DEEP_SUBSCRIBERS;
    worst_case.saturating_sub(shallow * (limits::RECORD_DEPTH - limits::BUFFER))
}

/// Limits every service is opened with. Opening values are minimum requirements in
/// iceoryx2, and a service must be created with the largest; one set for all keeps that true.
pub mod limits {
    /// Publishers per topic (several controllers publish commands; a restarted process
    /// briefly overlaps with its dead predecessor until cleanup).
    pub const MAX_PUBLISHERS: usize = 8;
    /// Subscribers per topic (the state has the most: controllers, logger, supervisor).
    pub const MAX_SUBSCRIBERS: usize = 8;
    /// Nodes in a run: every process, with room for restarted ones and observers.
    pub const MAX_NODES: usize = 32;
    /// Samples a subscriber may hold unread: 128 ticks at 1 kHz.
    pub const BUFFER: usize = 128;
    /// A late or restarted subscriber gets the last two samples of each publisher: a
    /// restarted lockstep plant needs the phase of its tick, sent before the next one.
    pub const HISTORY: usize = 2;
    /// What the run's logger alone gets: this many samples unread, and as history when it
    /// (re)starts, so that a restarted logger records what its predecessor had not flushed
    /// and what was sent while none ran. 1,024 ticks: a kill ([`LOGGER_HANG`] for a hang,
    /// a restart, and the unflushed part) is about half of it at 1 kHz.
    pub const RECORD_DEPTH: usize = 1024;
    /// Loggers with a deep buffer on one service at once: the live one and a dead
    /// predecessor the supervisor has not cleaned up yet. Publishers preallocate for them
    /// only ([`preallocated`](super::preallocated)), not for every subscriber.
    pub const DEEP_SUBSCRIBERS: usize = 2;
    /// The supervisor kills a silent logger after this (or the mission's hang timeout if
    /// shorter): a stopped logger's loss is covered by [`RECORD_DEPTH`] only while the
    /// stop, the restart and the unflushed part fit in it.
    pub const LOGGER_HANG: std::time::Duration = std::time::Duration::from_millis(250);
    /// Notifiers per wake service: every publisher that wakes the process, with room for
    /// restarts.
    pub const MAX_NOTIFIERS: usize = 32;
    /// Listeners per wake service: its one process (and a predecessor not yet cleaned up).
    pub const MAX_LISTENERS: usize = 4;
}

/// A failure of the bus: which operation on which service, with iceoryx2's own error.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// A run prefix or root that iceoryx2 does not accept.
    #[error("`{name}` is not a valid iceoryx2 {what}")]
    Name {
        /// What the string is (`run prefix`, `run root`).
        what: &'static str,
        /// The string as given.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: SemanticStringError,
    },
    /// A service name that iceoryx2 does not accept.
    #[error("`{name}` is not a valid iceoryx2 service name")]
    ServiceName {
        /// The service name as built.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: ServiceNameError,
    },
    /// The process could not create its node in the run.
    #[error("joining run {prefix} as {role}")]
    Join {
        /// The run's prefix.
        prefix: String,
        /// The process joining (its `Role` as text).
        role: String,
        /// iceoryx2's error.
        #[source]
        source: NodeCreationFailure,
    },
    /// A publish-subscribe service could not be opened or created.
    #[error("opening {service}")]
    OpenTopic {
        /// The topic's service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// An event (wake) service could not be opened or created.
    #[error("opening {service}")]
    OpenEvent {
        /// The event service's name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: EventOpenOrCreateError,
    },
    /// A publisher could not be created.
    #[error("publisher on {service}")]
    Publisher {
        /// The topic's service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("subscriber on {service}")]
    Subscriber {
        /// The topic's service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: SubscriberCreateError,
    },
    /// A notifier on a wake service could not be created.
    #[error("notifier on {service}")]
    Notifier {
        /// The wake service's name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: NotifierCreateError,
    },
    /// The process's listener on its wake service could not be created.
    #[error("listener on {service}")]
    Listener {
        /// The wake service's name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: ListenerCreateError,
    },
    /// No sample could be loaned (every one is held by subscribers).
    #[error("loaning a sample on {service}")]
    Loan {
        /// The topic's service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: LoanError,
    },
    /// A loaned sample could not be sent.
    #[error("sending on {service}")]
    Send {
        /// The topic's service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: SendError,
    },
    /// A consumer's wake service could not be notified.
    #[error("waking a consumer of {service}")]
    Notify {
        /// The topic whose consumer was woken.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: NotifierNotifyError,
    },
    /// A sample could not be received.
    #[error("receiving on {service}")]
    Receive {
        /// The topic's service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: ReceiveError,
    },
    /// A port could not update its connections to new peers.
    #[error("updating the connections of {service}")]
    Connections {
        /// The topic's service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: ConnectionFailure,
    },
    /// Waiting on the process's wake service failed.
    #[error("waiting on {service}")]
    Wait {
        /// The wake service's name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: ListenerWaitError,
    },
}

/// A publish-subscribe topic of payload `T`.
pub struct Topic<T> {
    /// The iceoryx2 service name (`tandem/...`, under the run's prefix).
    pub name: &'static str,
    _payload: PhantomData<T>,
}

impl<T> Topic<T> {
    const fn new(name: &'static str) -> Self {
        Self {
            name,
            _payload: PhantomData,
        }
    }
}

/// Every topic of a run, for code that handles them by value (the logger, the runtime).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TopicId {
    /// [`PLANT_STATE`].
    State,
    /// [`COMMAND`].
    Command,
    /// [`COOP_REQUEST`].
    Request,
    /// [`COOP_VELOCITY`].
    Velocity,
    /// [`PHASE`].
    Phase,
    /// [`STATUS`].
    Status,
    /// [`EVENTS`].
    Events,
    /// [`RESTORE`].
    Restore,
    /// [`TIMING`].
    Timing,
    /// [`LOGGER_PROGRESS`].
    Progress,
}

impl TopicId {
    /// The service name.
    pub const fn name(self) -> &'static str {
        match self {
            TopicId::State => PLANT_STATE.name,
            TopicId::Command => COMMAND.name,
            TopicId::Request => COOP_REQUEST.name,
            TopicId::Velocity => COOP_VELOCITY.name,
            TopicId::Phase => PHASE.name,
            TopicId::Status => STATUS.name,
            TopicId::Events => EVENTS.name,
            TopicId::Restore => RESTORE.name,
            TopicId::Timing => TIMING.name,
            TopicId::Progress => LOGGER_PROGRESS.name,
        }
    }
}

/// Plant state, once per tick. Plant -> controllers, logger, supervisor.
pub const PLANT_STATE: Topic<PlantState> = Topic::new("tandem/plant/state");
/// Velocity commands. Controllers -> plant.
pub const COMMAND: Topic<Command> = Topic::new("tandem/command");
/// First-pass results in cooperative actions. Controllers -> coordinator.
pub const COOP_REQUEST: Topic<CoopRequest> = Topic::new("tandem/coop/request");
/// Feasible cooperative velocities. Coordinator -> controllers.
pub const COOP_VELOCITY: Topic<CoopVelocity> = Topic::new("tandem/coop/velocity");
/// Mission phase of each tick. Phase owner -> everyone.
pub const PHASE: Topic<MissionPhase> = Topic::new("tandem/mission/phase");
/// Task activations and errors. Controllers -> phase owner, logger.
pub const STATUS: Topic<ControllerStatus> = Topic::new("tandem/controller/status");
/// Process and fault events. Anyone -> logger, supervisor.
pub const EVENTS: Topic<ProcessEvent> = Topic::new("tandem/events");
/// The last state of a dead plant, for its restart to resume from. Supervisor -> plant.
pub const RESTORE: Topic<PlantState> = Topic::new("tandem/plant/restore");
/// Real-time timing statistics. Plant -> supervisor, at the end.
pub const TIMING: Topic<PlantTiming> = Topic::new("tandem/plant/timing");

/// How far the logger has recorded. Logger -> plant (lockstep pacing).
pub const LOGGER_PROGRESS: Topic<LoggerProgress> = Topic::new("tandem/logger/progress");

/// Name of the wake-up event service of `role`.
pub fn wake_service(role: &Role) -> String {
    format!("tandem/wake/{role}")
}

/// Which run this is: the iceoryx2 prefix (in `/dev/shm`) and root directory.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Run {
    /// Short, unique: `tdm<supervisor pid>x<counter>_`.
    pub prefix: String,
    /// iceoryx2 root for this run's service and node files.
    pub root: PathBuf,
}

impl Run {
    /// A run with `prefix`, its iceoryx2 files under `root`.
    pub fn new(prefix: impl Into<String>, root: impl Into<PathBuf>) -> Self {
        let mut root = root.into();
        if !root.as_os_str().to_string_lossy().ends_with('/') {
            root = PathBuf::from(format!("{}/", root.display()));
        }
        Self {
            prefix: prefix.into(),
            root,
        }
    }

    /// A fresh prefix for a run started by this process.
    pub fn fresh_prefix() -> String {
        use std::sync::atomic::{AtomicU32, Ordering};
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        format!(
            "tdm{}x{}_",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        )
    }

    /// The iceoryx2 config of this run.
    pub fn config(&self) -> Result<Config, BusError> {
        let mut config = Config::default();
        config.global.prefix =
            FileName::new(self.prefix.as_bytes()).map_err(|source| BusError::Name {
                what: "run prefix",
                name: self.prefix.clone(),
                source,
            })?;
        let root = self.root.to_string_lossy().into_owned();
        let path = Path::new(root.as_bytes()).map_err(|source| BusError::Name {
            what: "run root",
            name: root.clone(),
            source,
        })?;
        config.global.set_root_path(&path);
        Ok(config)
    }

    /// Removes what is left of this run in `/dev/shm` and its root directory. Call when no
    /// process of the run is alive.
    pub fn remove_files(&self) -> std::io::Result<usize> {
        let mut removed = 0;
        for entry in std::fs::read_dir("/dev/shm")? {
            let entry = entry?;
            if entry
                .file_name()
                .to_string_lossy()
                .starts_with(&self.prefix)
            {
                std::fs::remove_file(entry.path())?;
                removed += 1;
            }
        }
        if self.root.exists() {
            std::fs::remove_dir_all(&self.root)?;
        }
        Ok(removed)
    }

    /// Files of this run still in `/dev/shm`.
    pub fn shm_files(&self) -> Vec<String> {
        shm_files_with_prefix(&self.prefix)
    }
}

/// Files in `/dev/shm` whose name starts with `prefix`.
pub fn shm_files_with_prefix(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

/// The run prefix (`tdm<pid>x<n>_`) a `/dev/shm` file or root directory name starts with,
/// and the pid of the supervisor that made it.
pub fn run_prefix_of(name: &str) -> Option<(&str, u32)> {
    let rest = name.strip_prefix("tdm")?;
    let (pid, rest) = rest.split_once('x')?;
    let (counter, _) = rest.split_once('_')?;
    let all_digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !all_digits(pid) || !all_digits(counter) {
        return None;
    }
    let len = 3 + pid.len() + 1 + counter.len() + 1;
    Some((&name[..len], pid.parse().ok()?))
}

/// Removes what runs whose supervisor is gone left in `/dev/shm` and in `roots` (where
/// run roots are made: `roots/<prefix>/`), so that a killed run never blocks or litters
/// the next. A run some process of which still lives (an iceoryx2 node alive) is left
/// alone. The dead nodes' resources are removed through iceoryx2 first (their ports leave
/// the services, services without owners go), then whatever is left. Returns how many
/// `/dev/shm` files went.
pub fn remove_stale_runs(roots: &StdPath) -> usize {
    let mut prefixes = std::collections::BTreeSet::new();
    for dir in [StdPath::new("/dev/shm"), roots] {
        let Ok(entries) = std::fs::read_dir(dir) else {
            continue;
        };
        for entry in entries.filter_map(|e| e.ok()) {
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some((prefix, pid)) = run_prefix_of(&name) {
                if !StdPath::new(&format!("/proc/{pid}")).exists() {
                    prefixes.insert(prefix.to_string());
                }
            }
        }
    }
    let mut removed = 0;
    for prefix in prefixes {
        let run = Run::new(prefix.clone(), roots.join(&prefix));
        let before = run.shm_files().len();
        if run.remove_dead_nodes() && run.remove_files().is_ok() {
            removed += before;
        }
    }
    removed
}

impl Run {
    /// Removes the resources of the run's dead iceoryx2 nodes; false (nothing removed)
    /// when a node of the run is alive, or cannot be told apart from a live one.
    fn remove_dead_nodes(&self) -> bool {
        if !self.root.exists() {
            return true; // no node files: nothing for iceoryx2 to clean
        }
        let Ok(config) = self.config() else {
            return false;
        };
        let mut dead = Vec::new();
        let mut alive = false;
        let listed = Node::<ipc::Service>::list(&config, |state| {
            match state {
                NodeState::Dead(node) => dead.push(node),
                // Half-made (killed while it was created): nobody owns it.
                NodeState::Undefined(_) => {}
                NodeState::Alive(_) | NodeState::Inaccessible(_) => alive = true,
            }
            CallbackProgression::Continue
        });
        if listed.is_err() || alive {
            return false;
        }
        for node in dead {
            // Already removed by another cleaner, or not permitted: the files go below.
            let _ = node.try_remove_stale_resources();
        }
        true
    }
}

/// One process's connection to the run.
pub struct Bus {
    node: Node<ipc::Service>,
    epoch: u64,
    role: Role,
    admission: Admission,
}

impl Bus {
    /// Joins the run as `role` (a node of that name). Dead nodes of the run are
    /// cleaned up on the way (iceoryx2 does it at node creation).
    pub fn join(run: &Run, role: &Role) -> Result<Self, BusError> {
        set_log_level(LogLevel::Error);
        let config = run.config()?;
        let process = role.to_string();
        let name = NodeName::new(&process).map_err(|source| BusError::Name {
            what: "node name",
            name: process.clone(),
            source,
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            // We own SIGINT/SIGTERM (signal-hook); iceoryx2 must not replace the handlers.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|source| BusError::Join {
                prefix: run.prefix.clone(),
                role: process.clone(),
                source,
            })?;
        let epoch = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        Ok(Self {
            node,
            epoch,
            role: role.clone(),
            admission: admission_of(role),
        })
    }

    /// This process's epoch: it changes whenever the process starts again.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// The role this bus was joined as.
    pub fn role(&self) -> &Role {
        &self.role
    }

    fn pubsub<T: Payload>(
        &self,
        topic: &Topic<T>,
    ) -> Result<pubsub_factory::PortFactory<ipc::Service, T, ()>, BusError> {
        let name = ServiceName::new(topic.name).map_err(|source| BusError::ServiceName {
            name: topic.name.to_string(),
            source,
        })?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(limits::MAX_PUBLISHERS)
            .max_subscribers(limits::MAX_SUBSCRIBERS)
            .max_nodes(limits::MAX_NODES)
            .subscriber_max_buffer_size(limits::RECORD_DEPTH)
            .history_size(limits::RECORD_DEPTH)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|source| BusError::OpenTopic {
                service: topic.name,
                source,
            })
    }

    fn event(&self, name: &str) -> Result<event_factory::PortFactory<ipc::Service>, BusError> {
        let service = ServiceName::new(name).map_err(|source| BusError::ServiceName {
            name: name.to_string(),
            source,
        })?;
        self.node
            .service_builder(&service)
            .event()
            .max_notifiers(limits::MAX_NOTIFIERS)
            .max_listeners(limits::MAX_LISTENERS)
            .max_nodes(limits::MAX_NODES)
            .open_or_create()
            .map_err(|source| BusError::OpenEvent {
                service: name.to_string(),
                source,
            })
    }

    /// Creates every service of the run (the topics and the wake services of `processes`)
    /// and returns them, to be held until the run ends.
    pub fn create_all(&self, processes: &[Role]) -> Result<Services, BusError> {
        Ok(Services {
            _state: self.pubsub(&PLANT_STATE)?,
            _command: self.pubsub(&COMMAND)?,
            _request: self.pubsub(&COOP_REQUEST)?,
            _velocity: self.pubsub(&COOP_VELOCITY)?,
            _phase: self.pubsub(&PHASE)?,
            _status: self.pubsub(&STATUS)?,
            _events: self.pubsub(&EVENTS)?,
            _timing: self.pubsub(&TIMING)?,
            _restore: self.pubsub(&RESTORE)?,
            _progress: self.pubsub(&LOGGER_PROGRESS)?,
            _wakes: processes
                .iter()
                .map(|p| self.event(&wake_service(p)))
                .collect::<Result<_, _>>()?,
        })
    }

    /// A publisher on `topic` that wakes the processes in `wake` after each sample.
    pub fn outbox<T: Payload>(
        &self,
        topic: &Topic<T>,
        wake: &[Role],
    ) -> Result<Outbox<T>, BusError> {
        let publisher = self
            .pubsub(topic)?
            .publisher_builder()
            .override_sample_preallocation(preallocated)
            .create()
            .map_err(|source| BusError::Publisher {
                service: topic.name,
                source,
            })?;
        let notifiers = wake
            .iter()
            .map(|p| {
                let service = wake_service(p);
                self.event(&service)?
                    .notifier_builder()
                    .create()
                    .map_err(|source| BusError::Notifier { service, source })
            })
            .collect::<Result<_, _>>()?;
        Ok(Outbox {
            publisher,
            notifiers,
            seq: 0,
            epoch: self.epoch,
            service: topic.name,
        })
    }

    /// A subscriber on `topic`.
    pub fn inbox<T: Payload>(&self, topic: &Topic<T>) -> Result<Inbox<T>, BusError> {
        let depth = Depth::of(&self.role);
        let subscriber = self
            .pubsub(topic)?
            .subscriber_builder()
            .buffer_size(depth.buffer)
            .history_request(depth.history)
            .create()
            .map_err(|source| BusError::Subscriber {
                service: topic.name,
                source,
            })?;
        Ok(Inbox {
            subscriber,
            service: topic.name,
            gate: Gate::new(self.admission),
            limit: depth.buffer,
        })
    }

    /// This process's wake-up listener.
    pub fn wake(&self) -> Result<Wake, BusError> {
        self.wake_of(&self.role)
    }

    /// Removes the resources of dead processes of the run (before restarting one).
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }
}

/// Every service of a run, held open by the supervisor.
pub struct Services {
    _state: pubsub_factory::PortFactory<ipc::Service, PlantState, ()>,
    _command: pubsub_factory::PortFactory<ipc::Service, Command, ()>,
    _request: pubsub_factory::PortFactory<ipc::Service, CoopRequest, ()>,
    _velocity: pubsub_factory::PortFactory<ipc::Service, CoopVelocity, ()>,
    _phase: pubsub_factory::PortFactory<ipc::Service, MissionPhase, ()>,
    _status: pubsub_factory::PortFactory<ipc::Service, ControllerStatus, ()>,
    _events: pubsub_factory::PortFactory<ipc::Service, ProcessEvent, ()>,
    _timing: pubsub_factory::PortFactory<ipc::Service, PlantTiming, ()>,
    _restore: pubsub_factory::PortFactory<ipc::Service, PlantState, ()>,
    _progress: pubsub_factory::PortFactory<ipc::Service, LoggerProgress, ()>,
    _wakes: Vec<event_factory::PortFactory<ipc::Service>>,
}

/// Monotonic clock (ns), the stamp of every header.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// A publisher with its wake-ups.
pub struct Outbox<T: Payload> {
    publisher: Publisher<ipc::Service, T, ()>,
    notifiers: Vec<Notifier<ipc::Service>>,
    seq: u64,
    epoch: u64,
    service: &'static str,
}

impl<T: Payload> Outbox<T> {
    /// Sends `value` with this process's sequence number, epoch and clock stamped in its
    /// header (the tick is the caller's), then wakes the consumers. No allocation.
    pub fn send(&mut self, mut value: T) -> Result<(), BusError> {
        let h = value.header_mut();
        h.seq = self.seq;
        h.epoch = self.epoch;
        h.stamp_ns = now_ns();
        self.seq += 1;
        self.forward(&value)
    }

    /// Delivers the history (the last samples) to subscribers that connected since the last
    /// send: call it while idle, so that late and restarted processes catch up.
    pub fn refresh(&self) -> Result<(), BusError> {
        self.publisher
            .update_connections()
            .map_err(|source| BusError::Connections {
                service: self.service,
                source,
            })
    }
}

/// A subscriber.
pub struct Inbox<T: Payload> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    service: &'static str,
    gate: Gate,
    /// At most this many samples per [`Inbox::drain`]: its buffer.
    limit: usize,
}

impl<T: Payload> Inbox<T> {
    /// Calls `f` on the samples received since the last call, oldest first, at most one
    /// buffer's worth: a reader slower than its publisher (a starved logger) then still
    /// goes on to its other inboxes, instead of draining this one for ever while theirs
    /// overflow. Samples of publishers outside the run are dropped
    /// ([`Inbox::take_foreign`]). What arrived during the drain was notified, so the
    /// next wait does not sleep on it.
    pub fn drain(&self, f: impl FnMut(&T)) -> Result<usize, BusError> {
        self.drain_up_to(self.limit, f)
    }

    fn drain_up_to(&self, limit: usize, mut f: impl FnMut(&T)) -> Result<usize, BusError> {
        let mut n = 0;
        let service = self.service;
        for _ in 0..limit {
            let Some(sample) = self
                .subscriber
                .receive()
                .map_err(|source| BusError::Receive { service, source })?
            else {
                break;
            };
            if self.gate.admits(sample.header().publisher_id().value()) {
                f(&sample);
                n += 1;
            }
        }
        Ok(n)
    }

    /// The pid of a publisher outside the run whose samples were dropped since the last
    /// call (each such publisher once).
    pub fn take_foreign(&self) -> Option<u32> {
        self.gate.take_foreign()
    }

    /// The service's name.
    pub fn service(&self) -> &'static str {
        self.service
    }

    /// The newest sample received since the last call, if any.
    pub fn latest(&self) -> Result<Option<T>, BusError> {
        let mut last = None;
        self.drain_up_to(usize::MAX, |v| last = Some(*v))?;
        Ok(last)
    }
}

/// A process's wake-up listener.
pub struct Wake {
    listener: Listener<ipc::Service>,
    service: String,
}

impl Wake {
    /// Waits until woken or `timeout` passes; true when woken. Consumes every pending
    /// wake-up (one wait may stand for several samples: drain the inboxes after it).
    pub fn wait(&self, timeout: Duration) -> Result<bool, BusError> {
        // iceoryx2 turns the timeout into a socket timeval: under 1 us it becomes 0, which
        // the socket reads as "no timeout", and the wait would block for good.
        if timeout < Duration::from_micros(1) {
            return self.poll();
        }
        match self.listener.timed_wait(|_| {}, timeout) {
            Ok(n) => Ok(n > 0),
            // A signal (SIGTERM to stop us) interrupted the wait: the caller checks its flag.
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(false),
            Err(source) => Err(BusError::Wait {
                service: self.service.clone(),
                source,
            }),
        }
    }

    /// Consumes pending wake-ups without waiting; true if there were any.
    pub fn poll(&self) -> Result<bool, BusError> {
        let n = self
            .listener
            .try_wait(|_| {})
            .map_err(|source| BusError::Wait {
                service: self.service.clone(),
                source,
            })?;
        Ok(n > 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_runs_logger_subscribes_deep() {
        assert_eq!(Depth::of(&Role::Logger).history, limits::RECORD_DEPTH);
        assert_eq!(Depth::of(&Role::Logger).buffer, limits::RECORD_DEPTH);
        for role in [
            Role::Plant,
            Role::controller("left"),
            Role::Coordinator,
            Role::Supervisor,
            Role::observer("record"),
        ] {
            let d = Depth::of(&role);
            assert_eq!(
                (d.buffer, d.history),
                (limits::BUFFER, limits::HISTORY),
                "{role}"
            );
        }
    }

    #[test]
    fn publishers_preallocate_for_two_deep_buffers_and_shallow_others() {
        // iceoryx2's worst case: every subscriber's buffer and borrowed samples, the
        // history, the publisher's loans.
        let (borrowed, loans) = (2, 2);
        let worst = limits::MAX_SUBSCRIBERS * (limits::RECORD_DEPTH + borrowed)
            + limits::RECORD_DEPTH
            + loans;
        let shallow = limits::MAX_SUBSCRIBERS - limits::DEEP_SUBSCRIBERS;
        assert_eq!(
            preallocated(worst),
            shallow * (limits::BUFFER + borrowed)
                + limits::DEEP_SUBSCRIBERS * (limits::RECORD_DEPTH + borrowed)
                + limits::RECORD_DEPTH
                + loans
        );
        assert!(preallocated(worst) * 2 < worst);
    }

    #[test]
    fn the_record_depth_covers_a_logger_hang_its_restart_and_its_unflushed_part() {
        // At 1 kHz; the restart (backoff, start, connect) measured at about 0.15 s, the
        // unflushed part at most 0.1 s, a heartbeat's lateness 0.1 s.
        let ticks = |s: f64| (s * 1000.0) as usize;
        let window = ticks(limits::LOGGER_HANG.as_secs_f64() + 0.1 + 0.15 + 0.1);
        assert!(window * 3 / 2 <= limits::RECORD_DEPTH, "{window}");
    }

    #[test]
    fn run_prefixes_are_read_from_file_and_directory_names() {
        assert_eq!(
            run_prefix_of("tdm9889x0_1980704245276496712131758008053.event"),
            Some(("tdm9889x0_", 9889))
        );
        assert_eq!(run_prefix_of("tdm12x3_"), Some(("tdm12x3_", 12)));
        for other in ["tdmx0_", "tdm12x_", "tdm12x3", "tdm1a2x3_", "iox2_x", "tdm"] {
            assert_eq!(run_prefix_of(other), None, "{other}");
        }
    }

    #[test]
    fn a_run_with_a_live_process_is_not_stale_even_when_its_supervisor_is_gone() {
        // A pid that is gone: a child that ran and was reaped.
        let mut gone = std::process::Command::new("true").spawn().unwrap();
        gone.wait().unwrap();
        let prefix = format!("tdm{}x0_", gone.id());
        let roots = std::env::temp_dir().join(format!("tandem-stale-{}", std::process::id()));
        let run = Run::new(prefix.clone(), roots.join(&prefix));
        let bus = Bus::join(&run, &Role::Plant).unwrap();
        let services = bus.create_all(&[Role::Plant]).unwrap();
        let files = run.shm_files();
        assert!(!files.is_empty());
        assert_eq!(remove_stale_runs(&roots), 0);
        assert_eq!(run.shm_files(), files, "a live node's run is left alone");
        assert!(run.root.exists());
        drop((services, bus));
        remove_stale_runs(&roots);
        assert!(run.shm_files().is_empty());
        assert!(!run.root.exists());
        let _ = std::fs::remove_dir_all(&roots);
    }
}
