//! Regularized pseudo-inverse of symmetric positive semi-definite matrices.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimDiff, DimSub, OMatrix, SymmetricEigen, U1};

use crate::bell::decreasing;
use crate::SolverParams;

/// Regularized pseudo-inverse `M# = V diag(s_i / (s_i^2 + p_i)) U^T` of a symmetric PSD `M`,
/// with `p_i = Decreasing(0, threshold, 0, lambda, s_i)`.
///
/// Computed from the symmetric eigen-decomposition `M = V L V^T`, which for a symmetric
/// matrix is an SVD with `s_i = |l_i|` and `u_i = sign(l_i) v_i`; so
/// `M# = sum_i l_i / (l_i^2 + p(|l_i|)) v_i v_i^T`, equal to the SVD form up to rounding.
pub fn regularized_pinv_sym<D>(m: OMatrix<f64, D, D>, params: &SolverParams) -> OMatrix<f64, D, D>
where
    D: Dim + DimSub<U1>,
    DefaultAllocator: Allocator<D, D> + Allocator<D> + Allocator<DimDiff<D, U1>>,
{
    let (n, _) = m.shape_generic();
    let eig = SymmetricEigen::new(m);
    let mut out = OMatrix::<f64, D, D>::zeros_generic(n, n);
    for (i, &l) in eig.eigenvalues.iter().enumerate() {
        let p = decreasing(0.0, params.threshold, 0.0, params.lambda, l.abs());
        let denom = l * l + p;
        if denom == 0.0 {
            continue; // l == 0 and lambda == 0: the pure pseudo-inverse drops this direction
        }
        let f = l / denom;
        if f == 0.0 {
            continue;
        }
        let v = eig.eigenvectors.column(i);
        out.ger(f, &v, &v, 1.0);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, Matrix3};

    fn svd_form(m: &DMatrix<f64>, params: &SolverParams) -> DMatrix<f64> {
        let svd = m.clone().svd(true, true);
        let u = svd.u.unwrap();
        let vt = svd.v_t.unwrap();
        let n = m.nrows();
        let mut d = DMatrix::zeros(n, n);
        for i in 0..n {
            let s = svd.singular_values[i];
            let p = decreasing(0.0, params.threshold, 0.0, params.lambda, s);
            d[(i, i)] = s / (s * s + p);
        }
        vt.transpose() * d * u.transpose()
    }

    #[test]
    fn eigen_form_equals_svd_form() {
        let params = SolverParams::default();
        // Rank-deficient PSD with one singular value inside the regularization band.
        let a = Matrix3::new(1.0, 0.2, 0.0, 0.2, 0.5, 0.0, 0.0, 0.0, 0.004);
        let b = Matrix3::new(0.3, -0.1, 0.7, 0.0, 0.2, 0.1, 0.0, 0.0, 0.0);
        for m in [
            a,
            b.transpose() * b,
            Matrix3::zeros(),
            Matrix3::identity() * 1e-3,
        ] {
            let fast = regularized_pinv_sym(m, &params);
            let slow = svd_form(&DMatrix::from_column_slice(3, 3, m.as_slice()), &params);
            for (x, y) in fast.iter().zip(slow.iter()) {
                assert!((x - y).abs() < 1e-12, "{fast} vs {slow}");
            }
        }
    }

    #[test]
    fn well_conditioned_is_the_inverse() {
        let m = Matrix3::new(2.0, 0.5, 0.0, 0.5, 1.0, 0.1, 0.0, 0.1, 3.0);
        let inv = regularized_pinv_sym(m, &SolverParams::default());
        assert!((inv * m - Matrix3::identity()).abs().max() < 1e-12);
    }
}
