//! The mission file as written: TOML through serde, every key checked, with spans kept for
//! error messages. [`crate::Mission::parse`] turns it into a [`crate::Mission`].

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

use crate::model::{Control, Engine, ModelName, SaturationNorm, Scheme, TaskKind};

/// Transition shape into an action.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// Activations blended over `mission.transition_s`.
    Smooth,
    /// Activations switched at once.
    Binary,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    pub mission: RawMission,
    #[serde(default)]
    pub world: RawWorld,
    pub robots: Vec<Spanned<RawRobot>>,
    #[serde(default)]
    pub goals: BTreeMap<String, Spanned<RawPose>>,
    pub tasks: Vec<Spanned<RawTask>>,
    pub actions: Vec<Spanned<RawAction>>,
    #[serde(default)]
    pub coordination: RawCoordination,
    #[serde(default)]
    pub faults: RawFaults,
    #[serde(default)]
    pub plant: RawPlant,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPlant {
    pub engine: Option<Spanned<Engine>>,
    pub object_mass_kg: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMission {
    pub name: String,
    pub control: Control,
    pub dt: Spanned<f64>,
    pub max_time_s: Spanned<f64>,
    #[serde(default)]
    pub transition_s: Option<Spanned<f64>>,
    #[serde(default)]
    pub rate_hz: Option<Spanned<f64>>,
    #[serde(default)]
    pub solver: RawSolver,
    /// Lets actions that hold the object be non-cooperative: the naive baseline, each
    /// arm on its own, to compare the cooperation with (docs/PHYSICS.md).
    #[serde(default)]
    pub naive_baseline: bool,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSolver {
    pub lambda: Option<Spanned<f64>>,
    pub threshold: Option<Spanned<f64>>,
    pub eta: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWorld {
    pub table_z: Option<Spanned<f64>>,
    pub seabed_z: Option<Spanned<f64>>,
    pub nodule: Option<Spanned<[f64; 3]>>,
    pub object: Option<Spanned<RawObject>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawObject {
    pub centre: Spanned<[f64; 3]>,
    #[serde(default)]
    pub rpy: Option<Spanned<[f64; 3]>>,
    pub length: Spanned<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPose {
    pub xyz: Spanned<[f64; 3]>,
    #[serde(default)]
    pub rpy: Option<Spanned<[f64; 3]>>,
    /// A second rotation applied after `rpy` (in the rotated frame), e.g. the course's
    /// `rpy(pi, pi/9, 0) * Rz(pi)`.
    #[serde(default)]
    pub then_rpy: Option<Spanned<[f64; 3]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRobot {
    pub name: Spanned<String>,
    pub model: Spanned<ModelName>,
    #[serde(default)]
    pub base: Option<Spanned<RawPose>>,
    #[serde(default)]
    pub tool: Option<Spanned<RawPose>>,
    #[serde(default)]
    /// Each joint spanned, so a joint outside its limits is pointed at.
    pub q0: Option<Spanned<[Spanned<f64>; 7]>>,
    #[serde(default)]
    pub vehicle0: Option<Spanned<[f64; 6]>>,
}

/// One task: the fields that apply depend on `kind` (checked when compiling).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTask {
    pub name: Spanned<String>,
    pub kind: Spanned<TaskKind>,
    pub robot: Option<Spanned<String>>,
    pub robots: Option<Spanned<Vec<String>>>,
    pub goal: Option<Spanned<String>>,
    pub gain: Option<Spanned<f64>>,
    pub saturation: Option<Spanned<f64>>,
    pub saturation_norm: Option<Spanned<SaturationNorm>>,
    pub buffer: Option<Spanned<f64>>,
    pub min: Option<Spanned<f64>>,
    pub band: Option<Spanned<f64>>,
    pub target: Option<Spanned<f64>>,
    pub activation: Option<Spanned<[f64; 2]>>,
    pub toward: Option<Spanned<String>>,
    pub yaw: Option<Spanned<f64>>,
    pub stress_gain: Option<Spanned<f64>>,
    pub scale: Option<Spanned<f64>>,
    pub position_tolerance: Option<Spanned<f64>>,
    pub angle_tolerance: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAction {
    pub name: Spanned<String>,
    pub tasks: Vec<Spanned<String>>,
    #[serde(default)]
    pub cooperative: bool,
    #[serde(default)]
    pub grasp: bool,
    #[serde(default)]
    pub transition: Option<Shape>,
    #[serde(default)]
    pub until: Option<Spanned<RawCondition>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCondition {
    #[serde(default)]
    pub reached: Vec<Spanned<String>>,
    #[serde(default)]
    pub engaged: Vec<Spanned<String>>,
    #[serde(default)]
    pub engaged_above: Option<Spanned<f64>>,
    #[serde(default)]
    pub after_s: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFaults {
    pub stale_ticks: Option<Spanned<u64>>,
    pub coop_wait_ticks: Option<Spanned<u64>>,
    pub lockstep_watchdog_s: Option<Spanned<f64>>,
    pub max_restarts: Option<Spanned<u64>>,
    pub restart_window_s: Option<Spanned<f64>>,
    pub backoff_initial_s: Option<Spanned<f64>>,
    pub backoff_max_s: Option<Spanned<f64>>,
    pub hang_timeout_s: Option<Spanned<f64>>,
    pub plant_host_timeout_s: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCoordination {
    pub scheme: Option<Spanned<Scheme>>,
    pub mu0: Option<Spanned<f64>>,
    pub stress_gain: Option<Spanned<f64>>,
    pub constraint_scale: Option<Spanned<f64>>,
}

impl RawTask {
    /// `(name, span)` of every optional field that is set.
    pub fn set_fields(&self) -> Vec<(&'static str, std::ops::Range<usize>)> {
        let mut out = Vec::new();
        macro_rules! check {
            ($($f:ident),*) => {$(
                if let Some(v) = &self.$f {
                    out.push((stringify!($f), v.span()));
                }
            )*};
        }
        check!(
            robot,
            robots,
            goal,
            gain,
            saturation,
            saturation_norm,
            buffer,
            min,
            band,
            target,
            activation,
            toward,
            yaw,
            stress_gain,
            scale,
            position_tolerance,
            angle_tolerance
        );
        out
    }
}
