//! What every task shares: its outcome, and the step that applies one level to the solver.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use tandem_robots::frames::saturate;
use tandem_tpik::Solver;

use crate::model::SaturationNorm;

/// A 6-vector twist `[w; v]`.
pub type Twist = SVector<f64, 6>;

/// How a task did this tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outcome {
    /// Largest entry of its activation, transition factor included.
    pub activation: f64,
    /// Main error: distance (m), angle (rad) or scalar, by kind.
    pub error: f64,
    /// Angular error where the task has one (rad).
    pub angle_error: f64,
    /// Whether its goal condition holds.
    pub reached: bool,
    /// The task's reference twist (object motion: the arm's `xref`).
    pub reference: Option<Twist>,
}

/// Applies one level, activation scaled by `factor`; returns the largest activation.
#[inline]
pub(super) fn level<const R: usize, const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    a: SVector<f64, R>,
    j: &SMatrix<f64, R, N>,
    x: &SVector<f64, R>,
) -> f64 {
    let a = a * factor;
    if factor > 0.0 {
        stack.level(&a, j, x);
    }
    a.max()
}

/// `v` scaled down to `limit` in `norm`, unchanged when it is within.
pub fn saturate_in(v: &Vector3<f64>, limit: f64, norm: SaturationNorm) -> Vector3<f64> {
    match norm {
        SaturationNorm::Euclidean => saturate(v, limit),
        SaturationNorm::Max => {
            let m = v.amax();
            if m > limit {
                v / m * limit
            } else {
                *v
            }
        }
    }
}

pub(super) fn clamp(x: f64, limit: f64) -> f64 {
    x.clamp(-limit, limit)
}

/// Rows of the vehicle's linear (`v`) or angular (`w`) columns.
pub(super) fn vehicle_block<const N: usize>(
    offset: usize,
    m: &Matrix3<f64>,
    angular: bool,
) -> SMatrix<f64, 3, N> {
    let mut j = SMatrix::<f64, 3, N>::zeros();
    let col = offset + if angular { 10 } else { 7 };
    j.fixed_view_mut::<3, 3>(0, col).copy_from(m);
    j
}
