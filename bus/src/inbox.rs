//! The subscriber port: a topic's samples, admitted only from the run's own processes,
//! drained at most one buffer at a time.

use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::ReceiveError;
use iceoryx2::prelude::*;
use tandem_messages::topics::Topic;
use tandem_messages::Payload;

use crate::admit::Gate;
use crate::holders::Holders;
use crate::limits::Depth;
use crate::node::{Bus, OpenError};

/// A failure of a subscriber.
#[derive(Debug, thiserror::Error)]
pub enum InboxError {
    /// Its service could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The subscriber could not be created.
    #[error("subscriber on {service}{holders}")]
    Subscriber {
        /// The topic's service name.
        service: &'static str,
        /// Who holds every slot, when that was the refusal.
        holders: Holders,
        /// iceoryx2's error.
        #[source]
        source: SubscriberCreateError,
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
    pub fn drain(&self, f: impl FnMut(&T)) -> Result<usize, InboxError> {
        self.drain_up_to(self.limit, f)
    }

    fn drain_up_to(&self, limit: usize, mut f: impl FnMut(&T)) -> Result<usize, InboxError> {
        let mut n = 0;
        let service = self.service;
        for _ in 0..limit {
            let Some(sample) = self
                .subscriber
                .receive()
                .map_err(|source| InboxError::Receive { service, source })?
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
    pub fn latest(&self) -> Result<Option<T>, InboxError> {
        let mut last = None;
        self.drain_up_to(usize::MAX, |v| last = Some(*v))?;
        Ok(last)
    }
}

impl Bus {
    /// A subscriber on `topic`.
    pub fn inbox<T: Payload>(&self, topic: &Topic<T>) -> Result<Inbox<T>, InboxError> {
        let depth = Depth::of(&self.role);
        let service = self.pubsub(topic)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(depth.buffer)
            .history_request(depth.history)
            .create()
            .map_err(|source| InboxError::Subscriber {
                service: topic.name,
                holders: Holders::of_subscribers(&service, &source, self.holders),
                source,
            })?;
        Ok(Inbox {
            subscriber,
            service: topic.name,
            gate: Gate::new(self.admission, self.run_pids.clone()),
            limit: depth.buffer,
        })
    }

    /// A subscriber on `topic` that admits what [`Bus::inbox`] does, except the samples
    /// this process published itself: a bridge must not send back what it republished.
    pub fn inbox_of_others<T: Payload>(&self, topic: &Topic<T>) -> Result<Inbox<T>, InboxError> {
        let mut inbox = self.inbox(topic)?;
        inbox.gate = Gate::new(
            self.admission.excluding(std::process::id()),
            self.run_pids.clone(),
        );
        Ok(inbox)
    }
}
