//! The command-line and system tests, one binary (ripgrep's layout): real processes, real
//! signals, real shared memory, sharing the helpers in `common`. Real-time stacks run one
//! at a time (`common::realtime_slot`).

mod common;

mod cli;
mod config_errors;
mod edges;
mod faults;
mod fuzz;
mod golden;
mod hosts;
mod layout;
mod link;
mod missions;
#[cfg(feature = "mujoco")]
mod mujoco;
mod plot;
mod record;
mod replay;
mod slots;
mod stack;
mod topology;
mod view;
mod xhost;
mod xhost_tls;
