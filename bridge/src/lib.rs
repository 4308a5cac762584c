//! The bridge of one host of a deployment: it forwards exactly the services that cross
//! the host boundary, both ways, over Zenoh, and wakes the local consumers of what it
//! republishes. Its decisions are the small types here: which services cross and which
//! wake-up each outgoing one rides on ([`Plan`]), what each peer may send ([`Origin`]), the keys and bytes on the wire
//! ([`wire`]), dropping duplicates ([`Dedup`]) and what to send again when a peer
//! (re)appears ([`Recent`]), the latency of each hop ([`Hops`]), when a write to the wire
//! is wedged ([`Stall`]), and the Zenoh settings ([`session`]). The bridge is a process of the run like any other ([`node::Bridge`]:
//! its start opens the Zenoh session and starts the threads that carry the samples,
//! `threads`); the `process` module is wiring.
#![warn(missing_docs)]

mod dedup;
mod hops;
pub mod node;
mod origin;
mod plan;
pub mod process;
mod recent;
pub mod session;
mod stall;
mod threads;
pub mod wire;

pub use dedup::Dedup;
pub use hops::Hops;
pub use origin::Origin;
pub use plan::{Lane, Plan, PlanError};
pub use recent::Recent;
pub use stall::{Stall, Verdict, Writing};
