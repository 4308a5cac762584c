//! The projectors an arm reports to the coordinator: onto the object twists it can
//! produce, or onto those its solver realizes without damping.

use nalgebra::SMatrix;
use tandem_tpik::bell::increasing;

use crate::model::{Coordination, Scheme};

/// Singular values of `J_o` at or below this are dropped from [`object_projector`].
pub const PROJECTOR_EPS: f64 = 1e-9;

/// `H = J_o pinv(J_o)`: the projector onto the object twists an arm can produce, built as
/// `U_r U_r^T` from the left singular vectors kept (singular values above
/// [`PROJECTOR_EPS`]), which makes it exactly symmetric.
pub fn object_projector(j_o: &SMatrix<f64, 6, 7>) -> SMatrix<f64, 6, 6> {
    let svd = nalgebra::SVD::new_unordered(*j_o, true, false);
    let u = svd.u.expect("U was requested");
    let mut h = SMatrix::<f64, 6, 6>::zeros();
    for (i, &s) in svd.singular_values.iter().enumerate() {
        if s > PROJECTOR_EPS {
            let ui = u.column(i);
            h.ger(1.0, &ui, &ui, 1.0);
        }
    }
    h
}

/// The `H` an arm reports to the coordinator under `coordination`'s scheme: ours, the
/// [`realizable_projector`] of the scaled level `s J_o`; the course's, `J_o pinv(J_o)`
/// ([`object_projector`]).
pub fn cooperation_projector(
    coordination: &Coordination,
    j_o: &SMatrix<f64, 6, 7>,
    threshold: f64,
) -> SMatrix<f64, 6, 6> {
    match coordination.scheme {
        Scheme::Tandem => realizable_projector(&(j_o * coordination.constraint_scale), threshold),
        Scheme::Course => object_projector(j_o),
    }
}

/// The projector onto the object twists the arm's solver realizes without damping, for a
/// level of Jacobian `j_o` whose Gram eigenvalues `sigma^2` the solver damps below
/// `threshold`: `H = sum_j Increasing(threshold, 2 threshold, 0, 1, sigma_j^2) u_j u_j^T`.
///
/// Equal to [`object_projector`] for a well-conditioned arm. Near a singularity it leaves
/// out the twists the arm would only produce in part, so that the coordinator asks every
/// arm for a twist they all achieve exactly (a damped arm would otherwise lag behind the
/// others and stress the object).
pub fn realizable_projector(j_o: &SMatrix<f64, 6, 7>, threshold: f64) -> SMatrix<f64, 6, 6> {
    let svd = nalgebra::SVD::new_unordered(*j_o, true, false);
    let u = svd.u.expect("U was requested");
    let mut h = SMatrix::<f64, 6, 6>::zeros();
    for (i, &s) in svd.singular_values.iter().enumerate() {
        let w = if threshold > 0.0 {
            increasing(threshold, 2.0 * threshold, 0.0, 1.0, s * s)
        } else {
            f64::from(s > PROJECTOR_EPS)
        };
        if w > 0.0 {
            let ui = u.column(i);
            h.ger(w, &ui, &ui, 1.0);
        }
    }
    h
}
