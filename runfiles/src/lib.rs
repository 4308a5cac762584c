//! The files of a run, as plain serde data: `run.json` ([`RunInfo`], where a client finds
//! the run), `summary.json` ([`LaunchSummary`], what came of it), `host.json`
//! ([`HostSummary`], a host of a deployment that does not run the plant) and `bridge.json`
//! ([`BridgeReport`], what a host's bridge measured). The supervisor and the bridge write
//! them, `tandem top`, `tandem soak` and the tests read them; the keys are documented
//! (docs/ABI.md, docs/RELIABILITY.md, docs/DEPLOY.md) and stay as they are.
//!
//! A crate of its own: a reader of the files needs no supervisor, and the supervisor's fault
//! injection and the report of its faults need not import each other.

mod bridge;
mod fault;
mod host;
mod run;
mod summary;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use bridge::{BridgeReport, HopReport};
pub use fault::{FaultKind, FaultReport};
pub use host::HostSummary;
pub use run::RunInfo;
pub use summary::{
    deterministic_differences, LaunchSummary, Percentiles, ProcessReport, RealtimeTiming,
    RobotLatency, StageBudget, Timing,
};

/// A run file that could not be read, parsed or written.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// Reading or writing it.
    #[error("{path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Its content.
    #[error("{path}: not a {what} written by tandem launch")]
    Json {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: serde_json::Error,
    },
}

/// Writes `value` as pretty JSON to `path`.
pub fn write<T: Serialize>(path: &Path, value: &T) -> Result<(), FileError> {
    let text = serde_json::to_string_pretty(value).map_err(|source| FileError::Json {
        path: path.to_path_buf(),
        what: "run file",
        source,
    })?;
    std::fs::write(path, text).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads a JSON file of type `T`.
pub fn read<T: for<'de> Deserialize<'de>>(path: &Path, what: &'static str) -> Result<T, FileError> {
    let text = std::fs::read_to_string(path).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| FileError::Json {
        path: path.to_path_buf(),
        what,
        source,
    })
}
