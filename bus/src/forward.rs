//! What a bridge between hosts needs of the bus: republishing a sample as its origin sent
//! it, an inbox that leaves out what this process republished itself, and a listener on
//! another process's wake service (the bridge is woken with a consumer on the other host).

use tandem_messages::{Payload, Role};

use crate::admit::Gate;
use crate::{wake_service, Bus, BusError, Inbox, Outbox, Topic, Wake};

impl<T: Payload> Outbox<T> {
    /// Republishes `value` with its header as its origin stamped it (tick, sequence,
    /// epoch, send time), then wakes the consumers. No allocation.
    pub fn forward(&mut self, value: &T) -> Result<(), BusError> {
        let service = self.service;
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|source| BusError::Loan { service, source })?;
        sample
            .write_payload(*value)
            .send()
            .map_err(|source| BusError::Send { service, source })?;
        for n in &self.notifiers {
            n.notify()
                .map_err(|source| BusError::Notify { service, source })?;
        }
        Ok(())
    }
}

impl Bus {
    /// A subscriber on `topic` that admits what [`Bus::inbox`] does, except the samples
    /// this process published itself: a bridge must not send back what it republished.
    pub fn inbox_of_others<T: Payload>(&self, topic: &Topic<T>) -> Result<Inbox<T>, BusError> {
        let mut inbox = self.inbox(topic)?;
        inbox.gate = Gate::new(self.admission.excluding(std::process::id()));
        Ok(inbox)
    }

    /// A listener on the wake service of `role` (another process's): woken whenever it is.
    pub fn wake_of(&self, role: &Role) -> Result<Wake, BusError> {
        let service = wake_service(role);
        let listener = self
            .event(&service)?
            .listener_builder()
            .create()
            .map_err(|source| BusError::Listener {
                service: service.clone(),
                source,
            })?;
        Ok(Wake { listener, service })
    }
}
