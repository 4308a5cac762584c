//! The literal formulas with dynamic-size matrices and an SVD.
//!
//! Used to check [`crate::Stack`] and as the baseline in the benchmarks: it allocates and
//! forms every `m x m` and `n x n` product the textbook way.

use nalgebra::{DMatrix, DVector};

use crate::bell::decreasing;
use crate::SolverParams;

/// One priority level: the diagonal of `A`, `J` (rows), and `xdot`.
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    /// Diagonal of the activation matrix `A` (one entry per row, in `[0, 1]`).
    pub activation: DVector<f64>,
    /// Task Jacobian `J`: one row per task variable, one column per control variable.
    pub jacobian: DMatrix<f64>,
    /// Reference rate `xdot` of the task variables.
    pub reference: DVector<f64>,
}

/// `V diag(s_i / (s_i^2 + p_i)) U^T` from an SVD.
pub fn regularized_pinv_svd(m: &DMatrix<f64>, params: &SolverParams) -> DMatrix<f64> {
    let svd = m.clone().svd(true, true);
    let (u, vt) = (svd.u.expect("u requested"), svd.v_t.expect("v_t requested"));
    let d = DVector::from_iterator(
        m.nrows().min(m.ncols()),
        svd.singular_values.iter().map(|&s| {
            let p = decreasing(0.0, params.threshold, 0.0, params.lambda, s);
            if s == 0.0 && p == 0.0 {
                0.0
            } else {
                s / (s * s + p)
            }
        }),
    );
    vt.transpose() * DMatrix::from_diagonal(&d) * u.transpose()
}

/// `X#(A, Q) = RegPinv(X^T A^T A X + X^T (I - A) A X + eta (I - Q)^T (I - Q)) X^T A^T A`.
pub fn icat_pinv(
    x: &DMatrix<f64>,
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    params: &SolverParams,
) -> DMatrix<f64> {
    let n = x.ncols();
    let m = x.nrows();
    let iq = DMatrix::identity(n, n) - q;
    let ia = DMatrix::identity(m, m) - a;
    let mm = x.transpose() * a.transpose() * a * x
        + x.transpose() * ia * a * x
        + params.eta * iq.transpose() * &iq;
    regularized_pinv_svd(&mm, params) * x.transpose() * a.transpose() * a
}

/// Solves a whole stack: every level in order, then the minimum-velocity level.
pub fn solve(dof: usize, levels: &[Level], params: &SolverParams) -> DVector<f64> {
    let mut rho = DVector::zeros(dof);
    let mut q = DMatrix::identity(dof, dof);
    let identity = DMatrix::identity(dof, dof);
    let min_velocity = Level {
        activation: DVector::from_element(dof, 1.0),
        jacobian: identity.clone(),
        reference: DVector::zeros(dof),
    };
    for level in levels.iter().chain(std::iter::once(&min_velocity)) {
        let a = DMatrix::from_diagonal(&level.activation);
        let x = &level.jacobian * &q;
        let p1 = icat_pinv(&x, &a, &q, params);
        let p2 = icat_pinv(&x, &a, &identity, params);
        let w = &x * p1;
        let qp2w = &q * &p2 * w;
        rho = (&identity - &qp2w * &level.jacobian) * rho + qp2w * &level.reference;
        q = &q * (&identity - p2 * x);
    }
    rho
}
