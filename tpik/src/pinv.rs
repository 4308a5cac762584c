//! Regularized pseudo-inverse of symmetric positive semi-definite matrices.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimDiff, DimSub, OMatrix, OVector, SymmetricEigen, U1};

use crate::bell::decreasing;
use crate::eigen::{spectral_apply, symmetric_eigen, Square};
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
    // Every eigenvalue at or above the threshold means no damping at all: then the
    // regularized inverse is the plain inverse, and a Cholesky factor is far cheaper
    // than an eigen-decomposition.
    if above_threshold(&m, params) {
        if let Some(chol) = m.clone().cholesky() {
            return chol.inverse();
        }
    }
    let (n, _) = m.shape_generic();
    let mut out = OMatrix::<f64, D, D>::zeros_generic(n, n);
    if let Some(split) = Split::of(&m) {
        for i in split.decoupled() {
            out[(i, i)] = damped_reciprocal(m[(i, i)], params);
        }
        if let Some((l, v)) = split.core_eigen(&m) {
            let core = split.core();
            let k = core.len();
            // The core's RegPinv, lower half, then scattered to both halves.
            let mut r = [[0.0; MAX_SPLIT]; MAX_SPLIT];
            for (l, v) in l[..k].iter().zip(&v[..k]) {
                let f = damped_reciprocal(*l, params);
                if f != 0.0 {
                    for b in 0..k {
                        let fvb = f * v[b];
                        for a in b..k {
                            r[b][a] += fvb * v[a];
                        }
                    }
                }
            }
            for b in 0..k {
                for a in b..k {
                    out[(core[a], core[b])] = r[b][a];
                    out[(core[b], core[a])] = r[b][a];
                }
            }
            return out;
        }
    }
    let eig = SymmetricEigen::new(m);
    for (i, &l) in eig.eigenvalues.iter().enumerate() {
        let f = damped_reciprocal(l, params);
        if f != 0.0 {
            let v = eig.eigenvectors.column(i);
            out.ger(f, &v, &v, 1.0);
        }
    }
    out
}

/// `RegPinv(M) v` for a symmetric PSD `M`, without forming `RegPinv(M)`: `O(n^2)` once
/// `M` is factored (Cholesky when no eigenvalue is below the threshold, else eigen).
pub fn regularized_solve_sym<D>(
    m: OMatrix<f64, D, D>,
    v: &OVector<f64, D>,
    params: &SolverParams,
) -> OVector<f64, D>
where
    D: Dim + DimSub<U1>,
    DefaultAllocator: Allocator<D, D> + Allocator<D> + Allocator<DimDiff<D, U1>>,
{
    if above_threshold(&m, params) {
        if let Some(chol) = m.clone().cholesky() {
            return chol.solve(v);
        }
    }
    let mut out = v.clone();
    out.fill(0.0);
    if let Some(split) = Split::of(&m) {
        for i in split.decoupled() {
            out[i] = damped_reciprocal(m[(i, i)], params) * v[i];
        }
        let core = split.core();
        let mut x = [0.0; MAX_SPLIT];
        for (x, &i) in x.iter_mut().zip(core) {
            *x = v[i];
        }
        if let Some(y) = spectral_apply(&split.core_block(&m), core.len(), &x, &|l| {
            damped_reciprocal(l, params)
        }) {
            for (y, &i) in y.iter().zip(core) {
                out[i] = *y;
            }
            return out;
        }
        if let Some((l, u)) = split.core_eigen(&m) {
            let k = core.len();
            let mut y = [0.0; MAX_SPLIT];
            for (l, u) in l[..k].iter().zip(&u[..k]) {
                let f = damped_reciprocal(*l, params);
                if f != 0.0 {
                    let dot: f64 = u[..k].iter().zip(&x[..k]).map(|(u, x)| u * x).sum();
                    let s = f * dot;
                    for (y, u) in y[..k].iter_mut().zip(&u[..k]) {
                        *y += s * u;
                    }
                }
            }
            for (y, &i) in y.iter().zip(core) {
                out[i] = *y;
            }
            return out;
        }
    }
    let eig = SymmetricEigen::new(m);
    for (i, &l) in eig.eigenvalues.iter().enumerate() {
        let f = damped_reciprocal(l, params);
        if f != 0.0 {
            let col = eig.eigenvectors.column(i);
            out.axpy(f * col.dot(v), &col, 1.0);
        }
    }
    out
}

/// Largest matrix [`Split`] handles: its index lists are fixed arrays, and it decomposes the
/// coupled block with a fixed-size eigen-decomposition, one size per match arm.
const MAX_SPLIT: usize = crate::eigen::MAX;

/// The rows of a symmetric matrix split into decoupled ones (every off-diagonal entry of
/// the row and column exactly zero) and the coupled core.
///
/// A permutation puts such a matrix in block-diagonal form `diag(M_core, D)`, so its
/// eigenpairs are exactly those of the core (on the core's coordinates) and `(d_i, e_i)`
/// for each decoupled row: the regularized inverse of the whole is assembled from a
/// decomposition of the (smaller) core, with no approximation. Levels often act on a few
/// control variables only (a joint-limit level on the joints, an altitude level on one
/// vehicle coordinate), which leaves such exact zeros.
struct Split {
    n: usize,
    coupled: [bool; MAX_SPLIT],
    core: [usize; MAX_SPLIT],
    k: usize,
}

impl Split {
    /// The split of `m` (all of it the core when every row is coupled), or `None` when `m`
    /// is larger than [`MAX_SPLIT`].
    fn of<D>(m: &OMatrix<f64, D, D>) -> Option<Self>
    where
        D: Dim,
        DefaultAllocator: Allocator<D, D>,
    {
        let n = m.nrows();
        if n > MAX_SPLIT {
            return None;
        }
        let mut split = Self {
            n,
            coupled: [false; MAX_SPLIT],
            core: [0; MAX_SPLIT],
            k: 0,
        };
        for i in 0..n {
            let coupled = (0..n).any(|j| j != i && (m[(i, j)] != 0.0 || m[(j, i)] != 0.0));
            if coupled {
                split.coupled[i] = true;
                split.core[split.k] = i;
                split.k += 1;
            }
        }
        Some(split)
    }

    /// The decoupled rows.
    fn decoupled(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.n).filter(|&i| !self.coupled[i])
    }

    /// The coupled rows, in order.
    fn core(&self) -> &[usize] {
        &self.core[..self.k]
    }

    /// The eigenpairs of the core block of `m` (see [`crate::eigen::symmetric_eigen`]),
    /// on the core's coordinates (`v[i][a]` belongs to row `core()[a]`); `None` in the
    /// (unseen) case that the iteration does not converge.
    fn core_eigen<D>(&self, m: &OMatrix<f64, D, D>) -> Option<([f64; MAX_SPLIT], Square)>
    where
        D: Dim,
        DefaultAllocator: Allocator<D, D>,
    {
        symmetric_eigen(&self.core_block(m), self.k)
    }

    /// The core block of `m`, in the leading rows and columns.
    fn core_block<D>(&self, m: &OMatrix<f64, D, D>) -> Square
    where
        D: Dim,
        DefaultAllocator: Allocator<D, D>,
    {
        let core = self.core();
        let mut a = [[0.0; MAX_SPLIT]; MAX_SPLIT];
        for (b, &jb) in core.iter().enumerate() {
            for (a, &ia) in a[b].iter_mut().zip(core) {
                *a = m[(ia, jb)];
            }
        }
        a
    }
}

/// How many rows of the symmetric `m` are coupled to another (the size of the block an
/// eigen-decomposition of `m` works on, see [`Split`]); all of them past [`MAX_SPLIT`].
pub(crate) fn coupled_rows<D>(m: &OMatrix<f64, D, D>) -> usize
where
    D: Dim,
    DefaultAllocator: Allocator<D, D>,
{
    Split::of(m).map_or(m.nrows(), |split| split.k)
}

/// Whether every eigenvalue of the symmetric `m` is above the threshold (`m - t I` is
/// positive definite), so that no damping applies.
fn above_threshold<D>(m: &OMatrix<f64, D, D>, params: &SolverParams) -> bool
where
    D: Dim,
    DefaultAllocator: Allocator<D, D>,
{
    let mut shifted = m.clone();
    for i in 0..shifted.nrows() {
        shifted[(i, i)] -= params.threshold;
    }
    shifted.cholesky().is_some()
}

/// `l / (l^2 + p(|l|))`, the regularized reciprocal of one eigenvalue.
#[inline]
fn damped_reciprocal(l: f64, params: &SolverParams) -> f64 {
    let p = decreasing(0.0, params.threshold, 0.0, params.lambda, l.abs());
    let denom = l * l + p;
    if denom == 0.0 {
        0.0 // l == 0 and lambda == 0: the pure pseudo-inverse drops this direction
    } else {
        l / denom
    }
}

/// A factor `F` (`n x m`) with `F F^T` the regularized pseudo-inverse of `B^T B` (`n x n`),
/// from the eigen-decomposition of the small `B B^T` (`m x m`), for `B` with `m < n` rows.
///
/// `B B^T = U L U^T` shares the non-zero eigenvalues of `B^T B`, whose eigenvectors are
/// `v_i = B^T u_i / sqrt(l_i)`; so `RegPinv(B^T B) = B^T U diag(1 / (l_i^2 + p_i)) U^T B`
/// and `F = B^T U diag(1 / (l_i^2 + p_i))^(1/2)`
/// (zero eigenvalues contribute nothing either way), with no division by a small value.
pub fn low_rank_regularized_pinv_factor<R, D>(
    b: &OMatrix<f64, R, D>,
    params: &SolverParams,
) -> OMatrix<f64, D, R>
where
    R: Dim,
    D: Dim,
    DefaultAllocator: Allocator<R, D> + Allocator<R, R> + Allocator<R> + Allocator<D, R>,
{
    low_rank_factor(b, params, true).expect("the eigen-decomposition always applies")
}

/// [`low_rank_regularized_pinv_factor`], or `None` when `eigen` is false and some
/// eigenvalue of `B B^T` is damped.
///
/// With no eigenvalue of `S = B B^T` below the threshold nothing is damped, and
/// `RegPinv(B^T B) = B^T S^-2 B` exactly: `F = B^T S^-1` from a Cholesky factor of `S`,
/// which is far cheaper than any eigen-decomposition (and `F` is only ever used as
/// `F F^T`, so it may differ from the eigen form's `F` by an orthogonal factor).
pub(crate) fn low_rank_factor<R, D>(
    b: &OMatrix<f64, R, D>,
    params: &SolverParams,
    eigen: bool,
) -> Option<OMatrix<f64, D, R>>
where
    R: Dim,
    D: Dim,
    DefaultAllocator: Allocator<R, D> + Allocator<R, R> + Allocator<R> + Allocator<D, R>,
{
    let small = b * b.transpose();
    if above_threshold(&small, params) {
        if let Some(chol) = small.clone().cholesky() {
            return Some(chol.solve(b).transpose());
        }
    }
    if !eigen {
        return None;
    }
    let fixed = (small.nrows() <= MAX_SPLIT)
        .then(|| {
            let mut a = [[0.0; MAX_SPLIT]; MAX_SPLIT];
            for (j, col) in a.iter_mut().enumerate().take(small.nrows()) {
                for (i, a) in col.iter_mut().enumerate().take(small.nrows()) {
                    *a = small[(i, j)];
                }
            }
            symmetric_eigen(&a, small.nrows())
        })
        .flatten();
    let (eigenvalues, mut u) = if let Some((l, v)) = fixed {
        let (r, _) = small.shape_generic();
        let eigenvalues = OVector::<f64, R>::from_fn_generic(r, U1, |i, _| l[i]);
        let u = OMatrix::<f64, R, R>::from_fn_generic(r, r, |i, j| v[j][i]);
        (eigenvalues, u)
    } else {
        crate::jacobi::symmetric_eigen(small)
    };
    for (i, &l) in eigenvalues.iter().enumerate() {
        // 1 / (l^2 + p): the regularized reciprocal divided by l, finite at l = 0.
        let p = decreasing(0.0, params.threshold, 0.0, params.lambda, l.abs());
        let denom = l * l + p;
        let scale: f64 = if denom == 0.0 { 0.0 } else { 1.0 / denom };
        // Columns scaled by sqrt: U diag(s) U^T = (U diag(sqrt s)) (U diag(sqrt s))^T.
        u.column_mut(i).scale_mut(scale.sqrt());
    }
    Some(b.tr_mul(&u)) // B^T U diag(sqrt s): n x m
}

/// The regularized pseudo-inverse of `B^T B` for `B` with fewer rows than columns, as a
/// matrix: see [`low_rank_regularized_pinv_factor`].
pub fn low_rank_regularized_pinv<R, D>(
    b: &OMatrix<f64, R, D>,
    params: &SolverParams,
) -> OMatrix<f64, D, D>
where
    R: Dim,
    D: Dim,
    DefaultAllocator:
        Allocator<R, D> + Allocator<R, R> + Allocator<R> + Allocator<D, D> + Allocator<D, R>,
{
    let f = low_rank_regularized_pinv_factor(b, params);
    &f * f.transpose()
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
    fn low_rank_form_equals_full_form() {
        let params = SolverParams::default();
        for scale in [1.0, 0.05, 0.003, 0.0] {
            let b = nalgebra::SMatrix::<f64, 2, 5>::from_fn(|r, c| {
                scale * ((r * 5 + c) as f64 * 0.7).sin()
            });
            let full = regularized_pinv_sym(b.transpose() * b, &params);
            let low = low_rank_regularized_pinv(&b, &params);
            // The full form sees its zero eigenvalues as +-1e-16 and turns them into
            // 1e-16 / lambda = 1e-12 noise; the low-rank form has no such terms.
            assert!(
                (full - low).abs().max() < 1e-11,
                "scale {scale}: {full} vs {low}"
            );
        }
    }

    #[test]
    fn well_conditioned_is_the_inverse() {
        let m = Matrix3::new(2.0, 0.5, 0.0, 0.5, 1.0, 0.1, 0.0, 0.1, 3.0);
        let inv = regularized_pinv_sym(m, &SolverParams::default());
        assert!((inv * m - Matrix3::identity()).abs().max() < 1e-12);
    }
}
