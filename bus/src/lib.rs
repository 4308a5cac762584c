//! The iceoryx2 transport of a run: the services of the topic table, the one set of
//! limits, and the ports, one file each with its own error.
//!
//! Every process joins the run's [`Bus`] (its own node, under the run's prefix), then opens
//! [`Outbox`]es and [`Inbox`]es on [`Topic`]s. A process waits on its own [`Wake`] event
//! service; a publisher notifies the wake services of the processes that consume its topic.
//! The supervisor calls [`Bus::create_all`] before it starts any child and keeps the
//! services open: a child killed while creating a service can otherwise leave it unopenable.
//!
//! Files: `limits` (the limits, depths), `run` (the run's prefix and root, what runs
//! leave in `/dev/shm`), `node` (joining, opening services), `outbox`, `inbox`, `wake`
//! (the ports), `admit` (whose samples an inbox takes), `namespace` (the run's own
//! shared memory, invisible outside it).
#![warn(missing_docs)]

mod admit;
mod holders;
mod inbox;
pub mod limits;
mod namespace;
mod node;
mod outbox;
mod run;
mod wake;

pub use admit::{command_of, parent_of, Admission, Standing};
pub use holders::Holders;
pub use inbox::{Inbox, InboxError};
pub use limits::{preallocated, Depth, Limits};
pub use namespace::{Namespace, NamespaceError};
pub use node::{Bus, JoinError, OpenError, Services};
pub use outbox::{Outbox, OutboxError};
pub use run::{remove_stale_runs, run_prefix_of, shm_files_with_prefix, NameError, Run};
/// The topic table (declared in `tandem-messages`, no transport there).
pub use tandem_messages::topics::*;
use tandem_messages::Role;
pub use wake::{Wake, WakeError};

/// A failure of the bus: which operation on which service, with iceoryx2's own error.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// Joining the run.
    #[error(transparent)]
    Join(#[from] JoinError),
    /// Opening a service.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// A publisher.
    #[error(transparent)]
    Outbox(#[from] OutboxError),
    /// A subscriber.
    #[error(transparent)]
    Inbox(#[from] InboxError),
    /// The wake-up listener.
    #[error(transparent)]
    Wake(#[from] WakeError),
}

/// Name of the wake-up event service of `role`.
pub fn wake_service(role: &Role) -> String {
    format!("tandem/wake/{role}")
}

/// The wall clock (ns since 1970), the clock of every epoch (a process's start); 0 if the
/// clock is before 1970.
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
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
