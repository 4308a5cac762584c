//! The injected faults of a run and what came of them (docs/RELIABILITY.md).

use serde::{Deserialize, Serialize};
use tandem_messages::Role;

/// What a fault does to its target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultKind {
    /// SIGKILL once.
    Kill,
    /// SIGSTOP, then SIGCONT after a while.
    Stop,
    /// SIGKILL, and again at every restart.
    Crashloop,
}

/// One `--inject` fault and what came of it (docs/RELIABILITY.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    /// `kill`, `stop` or `crashloop`.
    pub kind: FaultKind,
    /// The process it hit.
    pub target: Role,
    /// When, in simulated time (s).
    pub at_s: f64,
    /// Plant ticks from the fault until the stack noticed (a fault event, or the exit).
    pub ticks_until_detected: Option<u64>,
    /// Plant ticks from the fault until every affected robot was held.
    pub ticks_until_held: Option<u64>,
    /// Wall time from the fault until the process was back (ms).
    pub restart_ms: Option<f64>,
    /// Largest grasp stress during the outage and a second of recovery (m).
    pub max_grasp_stress_m: f64,
    /// Largest internal force on the object in the same window (N): a physics plant
    /// only (absent for the kinematic one, which has no forces).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_internal_force_n: Option<f64>,
    /// Whether the mission completed.
    pub mission_completed: bool,
}
