//! `host.json`.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tandem_runtime::Mode;

use crate::{read, BridgeReport, FaultReport, FileError, ProcessReport, RunInfo};

/// `host.json` of a host of a deployment that does not run the plant: its own processes
/// and faults (the plant's host writes the run's `summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HostSummary {
    /// This host's name in the deployment.
    pub host: String,
    /// The timing mode.
    pub mode: Mode,
    /// Whether the plant's end of the run reached this host.
    pub plant_finished: bool,
    /// Wall time from the first start to the stop (s).
    pub wall_s: f64,
    /// Every child of this host, in start order (its bridge among them).
    pub processes: Vec<ProcessReport>,
    /// The faults injected on this host, in `--inject` order.
    pub faults: Vec<FaultReport>,
    /// The run on this host (as in `run.json`).
    pub run: RunInfo,
    /// What this host's bridge measured.
    pub bridge: Option<BridgeReport>,
}

impl HostSummary {
    /// Its file name in a run directory.
    pub const FILE: &'static str = "host.json";

    /// Reads `host.json` of the run directory `dir`.
    pub fn read(dir: &Path) -> Result<Self, FileError> {
        read(&dir.join(Self::FILE), "host.json")
    }
}
