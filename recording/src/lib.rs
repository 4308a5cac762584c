//! The MCAP recording of a tandem run, both ways: what its channels are ([`topics`],
//! [`MISSION_METADATA`]), writing it ([`Recorder`]) and reading it back ([`read`]).
//!
//! One channel per topic (its payload in CDR with a ros2msg schema, which Foxglove and the
//! mcap libraries decode: every field can be plotted),
//! `foxglove.FrameTransforms` for every link, tool and the object and a
//! `foxglove.SceneUpdate` drawing them (its 3D panel), and `foxglove.Log` for process and
//! fault events. Chunked, zstd-compressed, and flushed at
//! least every 100 ms so that a killed writer loses at most that: after every flush the
//! file on disk is a complete MCAP (every chunk closed, a footer), readable by any standard
//! reader (the `sink` module). Log time is the simulated time of the message's tick.
//!
//! No process here: the logger process (`tandem-logger`), `tandem record` and
//! `tandem sim --record` write through [`Recorder`]; `tandem plot` and `tandem replay` read
//! through [`read`].
#![warn(missing_docs)]

pub mod channels;
pub mod chunks;
pub mod encoding;
mod filter;
pub mod foxglove;
pub mod read;
pub mod resume;
pub mod scene;
pub mod schema;
mod sink;
pub mod throttle;
pub mod topics;
mod write;

pub use filter::{glob_match, TopicFilter};
pub use read::{MissionSource, ReadError, Recording, Stamped};
pub use resume::Recorded;
pub use write::Recorder;

use std::path::PathBuf;
use std::time::Duration;

use tandem_messages::Header;

// The writer's bounds and error, shared with `resume` (what earlier segments hold): here,
// so that neither of the two imports the other.

/// The open chunk is written at least this often (and every [`FLUSH_STATES`] plant states).
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(100);

/// The open chunk is written after this many plant states at the latest: a fast lockstep
/// run's unflushed part stays well inside what a restarted logger gets as history
/// (`tandem_bus::limits::RECORD_DEPTH`).
pub const FLUSH_STATES: u64 = 128;

/// A recording that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file could not be created or read (the recording, its config, an earlier segment).
    #[error("{}", .path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("writing the MCAP file")]
    Mcap(#[from] mcap::McapError),
    /// A message or schema did not encode.
    #[error("encoding a message as JSON")]
    Json(#[from] serde_json::Error),
    /// The mission config to store did not take its overrides.
    #[error(transparent)]
    Config(#[from] tandem_missions::ConfigError),
}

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
