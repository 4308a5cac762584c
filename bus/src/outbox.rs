//! The publisher port: a topic's samples, sent with their header stamped, each waking
//! the topic's consumers.

use iceoryx2::port::notifier::{Notifier, NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::update_connections::{ConnectionFailure, UpdateConnections};
use iceoryx2::port::{LoanError, SendError};
use iceoryx2::prelude::*;
use tandem_messages::topics::Topic;
use tandem_messages::{Payload, Role};

use crate::holders::Holders;
use crate::limits::preallocated;
use crate::node::{Bus, OpenError};
use crate::{now_ns, wake_service};

/// A failure of a publisher.
#[derive(Debug, thiserror::Error)]
pub enum OutboxError {
    /// Its service, or a consumer's wake service, could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The publisher could not be created.
    #[error("publisher on {service}{holders}")]
    Publisher {
        /// The topic's service name.
        service: &'static str,
        /// Who holds every slot, when that was the refusal.
        holders: Holders,
        /// iceoryx2's error.
        #[source]
        source: PublisherCreateError,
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
    /// The publisher could not update its connections to new subscribers.
    #[error("updating the connections of {service}")]
    Connections {
        /// The topic's service name.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: ConnectionFailure,
    },
}

/// A publisher with its wake-ups.
pub struct Outbox<T: Payload> {
    publisher: Publisher<ipc::Service, T, ()>,
    notifiers: Vec<Notifier<ipc::Service>>,
    seq: u64,
    epoch: u64,
    service: &'static str,
}

impl Bus {
    /// A publisher on `topic` that wakes the processes in `wake` after each sample.
    pub fn outbox<T: Payload>(
        &self,
        topic: &Topic<T>,
        wake: &[Role],
    ) -> Result<Outbox<T>, OutboxError> {
        let service = self.pubsub(topic)?;
        let subscribers = service.static_config().max_subscribers();
        let publisher = service
            .publisher_builder()
            .override_sample_preallocation(move |worst| preallocated(worst, subscribers))
            .create()
            .map_err(|source| OutboxError::Publisher {
                service: topic.name,
                holders: Holders::of_publishers(&service, &source, self.holders),
                source,
            })?;
        let notifiers = wake
            .iter()
            .map(|p| {
                let service = wake_service(p);
                self.event(&service)?
                    .notifier_builder()
                    .create()
                    .map_err(|source| OutboxError::Notifier { service, source })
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
}

impl<T: Payload> Outbox<T> {
    /// Sends `value` with this process's sequence number, epoch and clock stamped in its
    /// header (the tick is the caller's), then wakes the consumers. No allocation.
    pub fn send(&mut self, mut value: T) -> Result<(), OutboxError> {
        let h = value.header_mut();
        h.seq = self.seq;
        h.epoch = self.epoch;
        h.stamp_ns = now_ns();
        self.seq += 1;
        self.forward(&value)
    }

    /// Republishes `value` with its header as its origin stamped it (tick, sequence,
    /// epoch, send time), then wakes the consumers. No allocation. (A bridge between
    /// hosts forwards its peers' samples so.)
    pub fn forward(&mut self, value: &T) -> Result<(), OutboxError> {
        let service = self.service;
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|source| OutboxError::Loan { service, source })?;
        sample
            .write_payload(*value)
            .send()
            .map_err(|source| OutboxError::Send { service, source })?;
        for n in &self.notifiers {
            n.notify()
                .map_err(|source| OutboxError::Notify { service, source })?;
        }
        Ok(())
    }

    /// Delivers the history (the last samples) to subscribers that connected since the last
    /// send: call it while idle, so that late and restarted processes catch up.
    pub fn refresh(&self) -> Result<(), OutboxError> {
        self.publisher
            .update_connections()
            .map_err(|source| OutboxError::Connections {
                service: self.service,
                source,
            })
    }
}
