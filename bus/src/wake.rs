//! The wake-up listener: every process blocks on its own event service, which the
//! publishers of what it consumes notify.

use std::time::Duration;

use iceoryx2::port::listener::{Listener, ListenerCreateError, ListenerWaitError};
use iceoryx2::prelude::*;
use tandem_messages::Role;

use crate::node::{Bus, OpenError};
use crate::wake_service;

/// A failure of a wake-up listener.
#[derive(Debug, thiserror::Error)]
pub enum WakeError {
    /// The wake service could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The listener could not be created.
    #[error("listener on {service}")]
    Listener {
        /// The wake service's name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: ListenerCreateError,
    },
    /// Waiting failed.
    #[error("waiting on {service}")]
    Wait {
        /// The wake service's name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: ListenerWaitError,
    },
}

/// A process's wake-up listener.
pub struct Wake {
    listener: Listener<ipc::Service>,
    service: String,
}

impl Wake {
    /// Waits until woken or `timeout` passes; true when woken. Consumes every pending
    /// wake-up (one wait may stand for several samples: drain the inboxes after it).
    pub fn wait(&self, timeout: Duration) -> Result<bool, WakeError> {
        // iceoryx2 turns the timeout into a socket timeval: under 1 us it becomes 0, which
        // the socket reads as "no timeout", and the wait would block for good.
        if timeout < Duration::from_micros(1) {
            return self.poll();
        }
        match self.listener.timed_wait(|_| {}, timeout) {
            Ok(n) => Ok(n > 0),
            // A signal (SIGTERM to stop us) interrupted the wait: the caller checks its flag.
            Err(ListenerWaitError::InterruptSignal) => Ok(false),
            Err(source) => Err(WakeError::Wait {
                service: self.service.clone(),
                source,
            }),
        }
    }

    /// Consumes pending wake-ups without waiting; true if there were any.
    pub fn poll(&self) -> Result<bool, WakeError> {
        let n = self
            .listener
            .try_wait(|_| {})
            .map_err(|source| WakeError::Wait {
                service: self.service.clone(),
                source,
            })?;
        Ok(n > 0)
    }
}

impl Bus {
    /// This process's wake-up listener.
    pub fn wake(&self) -> Result<Wake, WakeError> {
        self.wake_of(&self.role)
    }

    /// A listener on the wake service of `role` (another process's): woken whenever it
    /// is (a bridge is woken with a consumer on the other host).
    pub fn wake_of(&self, role: &Role) -> Result<Wake, WakeError> {
        let service = wake_service(role);
        let listener = self
            .event(&service)?
            .listener_builder()
            .create()
            .map_err(|source| WakeError::Listener {
                service: service.clone(),
                source,
            })?;
        Ok(Wake { listener, service })
    }
}
