//! The MCAP recording of a tandem run, both ways: what its channels are ([`topics`],
//! [`MISSION_METADATA`]), writing it ([`Recorder`]) and reading it back ([`read`]).
//!
//! One channel per topic (JSON Schema + JSON, so Foxglove can plot every field),
//! `foxglove.FrameTransforms` for bases, vehicle, tools and object (its 3D panel), and
//! `foxglove.Log` for process and fault events. Chunked, zstd-compressed, and flushed at
//! least every 100 ms so that a killed writer loses at most that: after every flush the
//! file on disk is a complete MCAP (every chunk closed, a footer), readable by any standard
//! reader (the `sink` module). Log time is the simulated time of the message's tick.
//!
//! No process here: the logger process (`tandem-logger`), `tandem record` and
//! `tandem sim --record` write through [`Recorder`]; `tandem plot` and `tandem replay` read
//! through [`read`].
#![warn(missing_docs)]

mod filter;
mod foxglove;
pub mod read;
pub mod resume;
mod sink;
pub mod topics;
mod write;

pub use filter::{glob_match, TopicFilter};
pub use read::{MissionSource, ReadError, Recording, Stamped};
pub use resume::Recorded;
pub use write::{RecordError, Recorder, FLUSH_INTERVAL, FLUSH_STATES};

use tandem_messages::Header;

/// Name of the MCAP metadata record holding the mission config (keys `file`, `text` with the
/// overrides applied, `overrides` as a JSON array).
pub const MISSION_METADATA: &str = "tandem.mission";

/// The header every payload carries (for tests reading a recording back).
pub fn header_of(value: &serde_json::Value) -> Option<Header> {
    let h = value.get("header")?;
    Some(Header {
        tick: h.get("tick")?.as_u64()?,
        seq: h.get("seq")?.as_u64()?,
        epoch: h.get("epoch")?.as_u64()?,
        stamp_ns: h.get("stamp_ns")?.as_u64()?,
    })
}
