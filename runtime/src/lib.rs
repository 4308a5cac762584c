//! The process runtime: what every process of a run does the same way.
//!
//! A process is a small type behind [`Process`]: it is started, reacts to its inputs, and
//! is stopped. [`run`] does the rest, the same for all: joining the run, opening its ports,
//! the stop flag (SIGINT/SIGTERM), real-time setup, the heartbeat, the ready event, and the
//! wait loop (a wake-up event, or an absolute deadline). [`MemoryIo`] stands in for the bus
//! in unit tests, so that a process's decisions are tested with messages fed by hand.
//!
//! [`Topology`] is the one registry of a run's processes: their roles, the start and stop
//! order, the phase owner, and who wakes whom.

mod args;
mod executor;
mod memory;
mod misfits;
mod node;
pub mod rt;
mod runner;
mod topology;

pub use args::{Mode, RunArgs};
pub use executor::{ExecError, Executor, Tamper};
pub use memory::{MemoryIo, Owned};
pub use node::{Io, IoError, Msg, Next, Priority, Process, Spec, Woken};
pub use runner::{run, RunError};
pub use topology::Topology;
