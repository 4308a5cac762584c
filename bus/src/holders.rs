//! Who holds a service's slots: named when a port is refused because every publisher or
//! subscriber slot is taken, so that a client hogging them is found (pid and command).

use std::fmt;

use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSub;

use crate::admit::{command_of, parent_of, pid_of, Admission, Standing};

/// The processes holding a service's slots, told apart by whether they belong to the
/// run; empty when the refusal was not for slots.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Holders {
    /// Slots held by the run's own processes.
    pub run: usize,
    /// Processes outside the run holding slots: pid, command line.
    pub outside: Vec<(u32, String)>,
}

impl Holders {
    /// The publishers of `service` when `error` says every publisher slot is taken.
    pub fn of_publishers<T: std::fmt::Debug + ZeroCopySend>(
        service: &PubSub<ipc::Service, T, ()>,
        error: &PublisherCreateError,
        admission: Admission,
    ) -> Self {
        let mut pids = Vec::new();
        if *error == PublisherCreateError::ExceedsMaxSupportedPublishers {
            service.dynamic_config().list_publishers(|p| {
                pids.push(pid_of(p.publisher_id.value()));
                CallbackProgression::Continue
            });
        }
        Self::of(&pids, admission)
    }

    /// The subscribers of `service` when `error` says every subscriber slot is taken.
    pub fn of_subscribers<T: std::fmt::Debug + ZeroCopySend>(
        service: &PubSub<ipc::Service, T, ()>,
        error: &SubscriberCreateError,
        admission: Admission,
    ) -> Self {
        let mut pids = Vec::new();
        if *error == SubscriberCreateError::ExceedsMaxSupportedSubscribers {
            service.dynamic_config().list_subscribers(|s| {
                pids.push(pid_of(s.subscriber_id.value()));
                CallbackProgression::Continue
            });
        }
        Self::of(&pids, admission)
    }

    /// The holders of one slot each in `pids`, sorted by `admission`; each process
    /// outside the run named once.
    pub fn of(pids: &[u32], admission: Admission) -> Self {
        let mut h = Self::default();
        for &pid in pids {
            if admission.standing(pid, parent_of) == Standing::Foreign {
                if !h.outside.iter().any(|(p, _)| *p == pid) {
                    h.outside.push((pid, command_of(pid)));
                }
            } else {
                h.run += 1;
            }
        }
        h
    }
}

impl fmt::Display for Holders {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.run == 0 && self.outside.is_empty() {
            return Ok(());
        }
        write!(f, " (every slot taken: {} by the run's processes", self.run)?;
        for (i, (pid, command)) in self.outside.iter().enumerate() {
            let lead = if i == 0 {
                "; the others by processes outside the run: "
            } else {
                ", "
            };
            write!(f, "{lead}pid {pid} `{command}`")?;
        }
        write!(f, ")")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holders_outside_the_run_are_named_by_pid_and_command_once_each() {
        let me = std::process::id();
        let mut child = std::process::Command::new("sleep")
            .arg("5")
            .spawn()
            .unwrap();
        // The run is this process and its children: the sleep is of the run, pid 1 is not.
        let h = Holders::of(&[me, child.id(), 1, 1], Admission::run_of(me));
        child.kill().unwrap();
        child.wait().unwrap();
        assert_eq!(h.run, 2);
        assert_eq!(h.outside.len(), 1);
        assert_eq!(h.outside[0].0, 1);
        let text = h.to_string();
        assert!(
            text.starts_with(" (every slot taken: 2 by the run's processes; the others by processes outside the run: pid 1 `"),
            "{text}"
        );
        assert_eq!(Holders::default().to_string(), "");
    }
}
