//! `bridge.json`.

use serde::{Deserialize, Serialize};

/// `bridge.json`: what a host's bridge measured, written when it stops (docs/DEPLOY.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BridgeReport {
    /// The bridge's host.
    pub host: String,
    /// One-way latency of each incoming stream, from its sender's send to the republish
    /// here (the right arm's commands: `command.right`).
    pub streams: Vec<HopReport>,
    /// Samples that came again (a peer's resend, a restarted bridge) and were dropped.
    pub duplicates_dropped: u64,
    /// Samples this bridge sent again to a peer that (re)appeared.
    pub resent: u64,
    /// Samples that came in and cannot be of this run (an index outside it, a tick past
    /// its end, an epoch from the future: forged or broken), dropped.
    #[serde(default)]
    pub misfits_dropped: u64,
    /// Samples a peer sent about an arm or a controller its host does not run (another
    /// host's), dropped.
    #[serde(default)]
    pub not_theirs_dropped: u64,
}

impl BridgeReport {
    /// Its file name in a run directory.
    pub const FILE: &'static str = "bridge.json";
}

/// One incoming stream of a bridge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HopReport {
    /// The stream: a topic (`plant/state`), per robot for commands and requests
    /// (`command.right`).
    pub stream: String,
    /// Samples republished.
    pub samples: u64,
    /// Median one-way latency (us).
    pub p50_us: f64,
    /// 99th percentile (us).
    pub p99_us: f64,
    /// Largest (us).
    pub max_us: f64,
}
