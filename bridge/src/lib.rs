//! The bridge of one host of a deployment: it forwards exactly the services that cross
//! the host boundary, both ways, over Zenoh, and wakes the local consumers of what it
//! republishes. Its decisions are the small types here: which services cross and which
//! wake-up each outgoing one rides on ([`Plan`]), the keys and bytes on the wire
//! ([`wire`]), dropping duplicates ([`Dedup`]) and what to send again when a peer
//! (re)appears ([`Recent`]), the latency of each hop ([`Hops`]), and the Zenoh settings
//! ([`session`]). The `process` module is wiring.
#![warn(missing_docs)]

mod dedup;
mod hops;
mod plan;
pub mod process;
mod recent;
pub mod session;
pub mod wire;

pub use dedup::Dedup;
pub use hops::Hops;
pub use plan::{Lane, Plan, PlanError};
pub use recent::Recent;
