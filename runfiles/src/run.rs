//! `run.json`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::{read, FileError};

/// `run.json`: where a third-party client finds the run (see docs/ABI.md and examples/).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The iceoryx2 prefix of the run's files in `/dev/shm`.
    pub prefix: String,
    /// The iceoryx2 root directory of the run.
    pub root: PathBuf,
    /// The mission's name.
    pub mission: String,
    /// The mission config (canonical path).
    pub config: PathBuf,
    /// The `--set` overrides every process got.
    pub overrides: Vec<String>,
    /// The run's own namespace, which observers join (`tandem join`); none when the run
    /// shares the host's /dev/shm (`--bus shared`, or where a namespace is not permitted).
    #[serde(default)]
    pub namespace: Option<tandem_bus::Namespace>,
}

impl RunInfo {
    /// Its file name in a run directory.
    pub const FILE: &'static str = "run.json";

    /// Reads `run.json` from `path` (a run directory or the file itself).
    pub fn read(path: &Path) -> Result<Self, FileError> {
        let path = if path.is_dir() {
            path.join(Self::FILE)
        } else {
            path.to_path_buf()
        };
        read(&path, "run.json")
    }
}
