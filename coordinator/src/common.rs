//! The one object twist that `N` arms can all produce, nearest to the fused `xhat`:
//! fixed size and allocation-free, in time linear in `N`.
//!
//! The feasible cooperative twists are `H_k z_k` for the `z` nearest to `[xhat; ..; xhat]`
//! with `H_k z_k` equal for every arm (`z` in the null space of the constraint `C` of
//! [`crate::feasible_pair`]). Call that common twist `y`. For a given `y` in the range of
//! every `H_k`, the nearest `z_k` is `H_k^+ y + (I - R_k) xhat` (`R_k` the projector onto
//! the range of `H_k`, `H_k^+` its pseudo-inverse), at squared distance
//! `|H_k^+ y - R_k xhat|^2`. Summed over the arms and minimized over `y = P y` (`P` the
//! projector onto the intersection of the ranges):
//!
//! `P G P y = P sum_k H_k^+ xhat`, with `G = sum_k (H_k^+)^2`,
//!
//! a 6 x 6 system, where the pair's path takes the SVD of the `6(N-1) x 6N` matrix `C`
//! (cubic in `N`: 1.3 ms per tick for 16 arms).

use nalgebra::{Cholesky, SMatrix, SymmetricEigen};

use crate::{ArmRequest, Twist, NULLSPACE_EPS};

type M6 = SMatrix<f64, 6, 6>;

/// The range projector and the pseudo-inverse of a symmetric `h` (eigenvalues at or below
/// [`NULLSPACE_EPS`] count as zero).
fn range_and_pinv(h: &M6) -> (M6, M6) {
    let eig = SymmetricEigen::new(*h);
    let (mut range, mut pinv) = (M6::zeros(), M6::zeros());
    for (i, &l) in eig.eigenvalues.iter().enumerate() {
        if l > NULLSPACE_EPS {
            let v = eig.eigenvectors.column(i);
            range.ger(1.0, &v, &v, 1.0);
            pinv.ger(1.0 / l, &v, &v, 1.0);
        }
    }
    (range, pinv)
}

/// The common twist `y` of `arms` nearest to `xhat` (module docs); zero when their
/// ranges share no direction. A direction is shared when the squared distances from it
/// to the arms' ranges sum to at most [`NULLSPACE_EPS`].
pub fn common_twist(arms: &[ArmRequest], xhat: &Twist) -> Twist {
    let (mut outside, mut gram, mut rhs) = (M6::zeros(), M6::zeros(), Twist::zeros());
    for arm in arms {
        // The arms' H are symmetric by construction (sums of u u^T); average out rounding.
        let (range, pinv) = range_and_pinv(&((arm.h + arm.h.transpose()) * 0.5));
        outside += M6::identity() - range;
        gram += pinv * pinv;
        rhs += pinv * xhat;
    }
    let eig = SymmetricEigen::new(outside);
    let mut shared = M6::zeros();
    for (i, &l) in eig.eigenvalues.iter().enumerate() {
        if l <= NULLSPACE_EPS {
            let v = eig.eigenvectors.column(i);
            shared.ger(1.0, &v, &v, 1.0);
        }
    }
    // P G P + (I - P) is positive definite and maps the shared directions onto themselves,
    // so its solution for a shared right-hand side is shared too.
    let system = shared * gram * shared + (M6::identity() - shared);
    let Some(chol) = Cholesky::new((system + system.transpose()) * 0.5) else {
        return Twist::zeros();
    };
    shared * chol.solve(&(shared * rhs))
}
