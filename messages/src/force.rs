//! The grasp's forces as the plant reports them: this tick's internal force and torque on
//! the object, the run's largest, and a histogram of every held tick's, so that a
//! percentile survives a restart (it is in the checkpoint) and `tandem sim` and a launch
//! report the same one.
//!
//! Bins are logarithmic: bin `k >= 1` holds values in `[LOW * RATIO^(k-1), LOW * RATIO^k)`,
//! bin 0 everything below [`FORCE_LOW`], the last bin everything above (about 250 N or
//! N m). A percentile is the geometric middle of its bin: within `sqrt(RATIO)` (2.5 %) of
//! the exact one; one in the last bin reads as its lower edge.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::ZeroCopySend;

/// Rows of a histogram (serde's arrays stop at 32: bins are `rows x 32`).
pub const FORCE_ROWS: usize = 8;
/// Bins of a histogram.
pub const FORCE_BINS: usize = FORCE_ROWS * 32;
/// Upper edge of bin 0 (N or N m): forces below are noise of the solver.
pub const FORCE_LOW: f64 = 1e-3;
/// Ratio of a bin's edges: 256 bins span 1 mN to about 250 N.
pub const FORCE_RATIO: f64 = 1.05;

/// A histogram of one quantity over the ticks the object was held.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.ForceHistogram.v1")]
#[serde(default)]
pub struct ForceHistogram {
    /// Ticks per bin (see the module's bin edges).
    pub bins: [[u32; 32]; FORCE_ROWS],
}

impl ForceHistogram {
    /// The bin of value `x` (non-finite values in the last bin).
    pub fn bin(x: f64) -> usize {
        if x.is_nan() || x >= FORCE_LOW * FORCE_RATIO.powi(FORCE_BINS as i32 - 1) {
            return FORCE_BINS - 1;
        }
        if x < FORCE_LOW {
            return 0;
        }
        let k = ((x / FORCE_LOW).ln() / FORCE_RATIO.ln()).floor() as usize + 1;
        k.min(FORCE_BINS - 1)
    }

    /// Counts one tick's value.
    pub fn record(&mut self, x: f64) {
        let k = Self::bin(x);
        let c = &mut self.bins[k / 32][k % 32];
        *c = c.saturating_add(1);
    }

    /// Ticks counted.
    pub fn count(&self) -> u64 {
        self.bins.iter().flatten().map(|&c| u64::from(c)).sum()
    }

    /// The `p`-quantile (`p` in 0..=1): the geometric middle of the bin that holds it (0
    /// for bin 0); None when nothing was counted.
    pub fn quantile(&self, p: f64) -> Option<f64> {
        let n = self.count();
        if n == 0 {
            return None;
        }
        // The smallest value with at least p * n values at or below it.
        let rank = ((p.clamp(0.0, 1.0) * n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for k in 0..FORCE_BINS {
            seen += u64::from(self.bins[k / 32][k % 32]);
            if seen >= rank {
                return Some(match k {
                    0 => 0.0,
                    k if k == FORCE_BINS - 1 => FORCE_LOW * FORCE_RATIO.powi(k as i32 - 1),
                    k => FORCE_LOW * FORCE_RATIO.powf(k as f64 - 0.5),
                });
            }
        }
        None
    }
}

/// The internal force and torque on the carried object: the part of the arms' grasp
/// wrenches that cancels across the arms (squeezes or twists the object), not the part
/// that carries and accelerates it (docs/PHYSICS.md). Zero with the kinematic plant.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.GraspForce.v1")]
#[serde(default)]
pub struct GraspForce {
    /// This tick: the largest internal force of an arm (N).
    pub internal_n: f64,
    /// This tick: the largest internal torque of an arm, about the object's centre (N m).
    pub internal_nm: f64,
    /// The run's largest `internal_n` so far (N).
    pub max_internal_n: f64,
    /// The run's largest `internal_nm` so far (N m).
    pub max_internal_nm: f64,
    /// `internal_n` of every tick the object was held.
    pub histogram_n: ForceHistogram,
    /// `internal_nm` of every tick the object was held.
    pub histogram_nm: ForceHistogram,
}

impl GraspForce {
    /// Nothing measured (the kinematic plant).
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }

    /// This tick's internal force and torque, counted.
    pub fn record(&mut self, force_n: f64, torque_nm: f64) {
        self.internal_n = force_n;
        self.internal_nm = torque_nm;
        self.max_internal_n = self.max_internal_n.max(force_n);
        self.max_internal_nm = self.max_internal_nm.max(torque_nm);
        self.histogram_n.record(force_n);
        self.histogram_nm.record(torque_nm);
    }
}

/// Values of a physics engine's state a checkpoint holds (MuJoCo: two Pandas and the
/// object take 93; four Pandas 165).
pub const PHYSICS_VALUES: usize = PHYSICS_ROWS * 32;
/// Rows of [`PhysicsState::values`].
pub const PHYSICS_ROWS: usize = 6;

/// The engine's own state, so that the plant state is a complete checkpoint of a physics
/// world too (MuJoCo: time, joint positions and velocities, actuator activations and
/// controls, which constraints are on, the solver's warm start). Empty for the kinematic
/// plant.
#[repr(C)]
#[derive(
    Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("tandem.PhysicsState.v1")]
#[serde(default)]
pub struct PhysicsState {
    /// Values in use (0: no engine state).
    pub len: u32,
    /// The engine's state layout (MuJoCo: its `mjtState` bit mask).
    pub spec: u32,
    /// The values, row by row (the first `len`).
    pub values: [[f64; 32]; PHYSICS_ROWS],
}

impl PhysicsState {
    /// No engine state (the kinematic plant).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The values in use, as one slice.
    pub fn as_slice(&self) -> &[f64] {
        let len = (self.len as usize).min(PHYSICS_VALUES);
        &self.values.as_flattened()[..len]
    }

    /// Stores `values` (None: more than [`PHYSICS_VALUES`]).
    pub fn store(&mut self, spec: u32, values: &[f64]) -> Option<()> {
        let dst = self.values.as_flattened_mut().get_mut(..values.len())?;
        dst.copy_from_slice(values);
        self.len = values.len() as u32;
        self.spec = spec;
        Some(())
    }

    /// Room to write the values in place (all of it), then [`PhysicsState::set_len`].
    pub fn buffer(&mut self) -> &mut [f64] {
        self.values.as_flattened_mut()
    }

    /// The first `len` values of the buffer are in use, of layout `spec`.
    pub fn set_len(&mut self, spec: u32, len: usize) {
        self.len = len.min(PHYSICS_VALUES) as u32;
        self.spec = spec;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_are_logarithmic_and_a_quantile_is_within_its_bin() {
        assert_eq!(ForceHistogram::bin(0.0), 0);
        assert_eq!(ForceHistogram::bin(0.999e-3), 0);
        assert_eq!(ForceHistogram::bin(1e-3), 1);
        assert_eq!(ForceHistogram::bin(1.04e-3), 1);
        assert_eq!(ForceHistogram::bin(1.06e-3), 2);
        assert_eq!(ForceHistogram::bin(f64::NAN), FORCE_BINS - 1);
        assert_eq!(ForceHistogram::bin(1e12), FORCE_BINS - 1);
        // The forces of a grasp are inside the range, to 200 N.
        assert!(ForceHistogram::bin(200.0) < FORCE_BINS - 1);
        let mut big = ForceHistogram::default();
        big.record(100.0);
        assert!((big.quantile(0.5).unwrap() / 100.0 - 1.0).abs() < 0.025);
        let mut h = ForceHistogram::default();
        assert_eq!(h.quantile(0.99), None);
        // 99 ticks at 1 N, one at 10 N: the p99 is 1 N's bin, the max 10 N's.
        for _ in 0..99 {
            h.record(1.0);
        }
        h.record(10.0);
        assert_eq!(h.count(), 100);
        let p99 = h.quantile(0.99).unwrap();
        assert!((p99 / 1.0 - 1.0).abs() < 0.025, "{p99}");
        let max = h.quantile(1.0).unwrap();
        assert!((max / 10.0 - 1.0).abs() < 0.025, "{max}");
    }

    #[test]
    fn the_record_keeps_the_tick_and_the_running_maxima() {
        let mut f = GraspForce::default();
        f.record(2.0, 0.1);
        f.record(1.0, 0.3);
        assert_eq!((f.internal_n, f.internal_nm), (1.0, 0.3));
        assert_eq!((f.max_internal_n, f.max_internal_nm), (2.0, 0.3));
        assert_eq!(f.histogram_n.count(), 2);
    }

    #[test]
    fn a_physics_state_keeps_what_fits() {
        let mut p = PhysicsState::default();
        assert!(p.as_slice().is_empty());
        p.store(7, &[1.0, 2.0, 3.0]).unwrap();
        assert_eq!((p.as_slice(), p.spec), (&[1.0, 2.0, 3.0][..], 7));
        assert!(p.store(7, &[0.0; PHYSICS_VALUES + 1]).is_none());
        assert_eq!(p.as_slice().len(), 3);
    }
}
