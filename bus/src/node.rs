//! One process's node in the run, and the services it opens: every service is opened
//! through one function with one set of limits.

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::port_factory::{
    event as event_factory, publish_subscribe as pubsub_factory,
};
use iceoryx2::service::service_name::ServiceNameError;
use tandem_messages::topics::{Topic, TopicId, Visit};
use tandem_messages::{Payload, Role};

use crate::admit::{Admission, RunPids};
use crate::limits::{self, Limits};
use crate::run::{NameError, Run};
use crate::wake_service;

/// The process could not join the run.
#[derive(Debug, thiserror::Error)]
pub enum JoinError {
    /// The run's prefix, root or the node's name is not valid.
    #[error(transparent)]
    Name(#[from] NameError),
    /// iceoryx2 could not create the process's node.
    #[error("joining run {prefix} as {role}")]
    Node {
        /// The run's prefix.
        prefix: String,
        /// The process joining (its `Role` as text).
        role: String,
        /// iceoryx2's error.
        #[source]
        source: NodeCreationFailure,
    },
}

/// A service could not be opened (or created).
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// A service name that iceoryx2 does not accept.
    #[error("`{name}` is not a valid iceoryx2 service name")]
    ServiceName {
        /// The service name as built.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: ServiceNameError,
    },
    /// A publish-subscribe service.
    #[error("opening {service}")]
    Topic {
        /// The topic's service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// An event (wake) service.
    #[error("opening {service}")]
    Event {
        /// The event service's name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: EventOpenOrCreateError,
    },
}

/// Whose samples a process of `role` takes: a process of the run, only the run's (its
/// supervisor, known at the join, and the supervisor's children); an observer, anyone's.
fn admission_of(role: &Role) -> Admission {
    match role {
        Role::Supervisor => Admission::run_of(std::process::id()),
        Role::Observer(_) => Admission::ANYONE,
        _ => Admission::run_of(std::os::unix::process::parent_id()),
    }
}

/// Whom a refused port's error counts as the run's (see `Holders`): an observer takes
/// anyone's samples, but the slots of other observers are not the run's: it tells them
/// apart by the run's supervisor, whose pid the run's prefix holds.
fn holders_of(role: &Role, run: &Run) -> Admission {
    match (role, crate::run::run_prefix_of(&run.prefix)) {
        (Role::Observer(_), Some((_, supervisor))) => Admission::run_of(supervisor),
        _ => admission_of(role),
    }
}

/// One process's connection to the run.
pub struct Bus {
    node: Node<ipc::Service>,
    pub(crate) epoch: u64,
    pub(crate) role: Role,
    pub(crate) admission: Admission,
    /// How a refused port's error sorts the slots' holders.
    pub(crate) holders: Admission,
    /// The pids its inboxes have seen publish as the run's.
    pub(crate) run_pids: RunPids,
    /// What its services are opened (or created) with: the run's.
    limits: Limits,
}

impl Bus {
    /// Joins the run as `role` (a node of that name). Dead nodes of the run are
    /// cleaned up on the way (iceoryx2 does it at node creation).
    pub fn join(run: &Run, role: &Role) -> Result<Self, JoinError> {
        set_log_level(LogLevel::Error);
        let config = run.config()?;
        let process = role.to_string();
        let name = NodeName::new(&process).map_err(|source| NameError {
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
            .map_err(|source| JoinError::Node {
                prefix: run.prefix.clone(),
                role: process.clone(),
                source,
            })?;
        Ok(Self {
            node,
            epoch: crate::wall_ns(),
            role: role.clone(),
            admission: admission_of(role),
            holders: holders_of(role, run),
            run_pids: RunPids::default(),
            limits: run.limits,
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

    pub(crate) fn pubsub<T: Payload>(
        &self,
        topic: &Topic<T>,
    ) -> Result<pubsub_factory::PortFactory<ipc::Service, T, ()>, OpenError> {
        let name = ServiceName::new(topic.name).map_err(|source| OpenError::ServiceName {
            name: topic.name.to_string(),
            source,
        })?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(self.limits.publishers)
            .max_subscribers(self.limits.subscribers)
            .max_nodes(self.limits.nodes)
            .subscriber_max_buffer_size(limits::RECORD_DEPTH)
            .history_size(limits::RECORD_DEPTH)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|source| OpenError::Topic {
                service: topic.name,
                source,
            })
    }

    pub(crate) fn event(
        &self,
        name: &str,
    ) -> Result<event_factory::PortFactory<ipc::Service>, OpenError> {
        let service = ServiceName::new(name).map_err(|source| OpenError::ServiceName {
            name: name.to_string(),
            source,
        })?;
        self.node
            .service_builder(&service)
            .event()
            .max_notifiers(self.limits.notifiers)
            .max_listeners(limits::MAX_LISTENERS)
            .max_nodes(self.limits.nodes)
            .open_or_create()
            .map_err(|source| OpenError::Event {
                service: name.to_string(),
                source,
            })
    }

    /// Creates every service of the run (the topics and the wake services of `processes`)
    /// and returns them, to be held until the run ends.
    pub fn create_all(&self, processes: &[Role]) -> Result<Services, OpenError> {
        /// Opens one topic's service, to be held.
        struct Hold<'a>(&'a Bus);
        impl Visit for Hold<'_> {
            type Out = Result<Box<dyn std::any::Any>, OpenError>;
            fn visit<T: Payload>(self, topic: Topic<T>) -> Self::Out {
                Ok(Box::new(self.0.pubsub(&topic)?))
            }
        }
        Ok(Services {
            _topics: TopicId::ALL
                .iter()
                .map(|t| t.visit(Hold(self)))
                .collect::<Result<_, _>>()?,
            _wakes: processes
                .iter()
                .map(|p| self.event(&wake_service(p)))
                .collect::<Result<_, _>>()?,
        })
    }

    /// Removes the resources of dead processes of the run (before restarting one).
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }
}

/// Every service of a run, held open by the supervisor.
pub struct Services {
    _topics: Vec<Box<dyn std::any::Any>>,
    _wakes: Vec<event_factory::PortFactory<ipc::Service>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_observer_counts_as_the_runs_only_the_slots_of_the_runs_supervisor_and_children() {
        let run = Run::new("tdm4242x0_", "/tmp/tandem/tdm4242x0_");
        let observer = Role::observer("record.7");
        assert_eq!(admission_of(&observer), Admission::ANYONE);
        assert_eq!(holders_of(&observer, &run), Admission::run_of(4242));
        // A process of the run sorts them as it admits samples.
        assert_eq!(holders_of(&Role::Plant, &run), admission_of(&Role::Plant));
    }
}
