//! Cyclic Jacobi eigen-decomposition of small symmetric matrices.
//!
//! The fallback for the `m x m` problems of low-rank levels: those use [`crate::eigen`] up to
//! its 16 rows, this beyond them (it needs no `DimSub` bound, so the solver stays generic
//! over a level's row count) and should the QL iteration there not converge.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, U1};

/// Eigenvalues and eigenvectors (columns) of the symmetric `a`.
pub fn symmetric_eigen<D>(mut a: OMatrix<f64, D, D>) -> (OVector<f64, D>, OMatrix<f64, D, D>)
where
    D: Dim,
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let (d, _) = a.shape_generic();
    let n = a.nrows();
    let mut v = OMatrix::<f64, D, D>::identity_generic(d, d);
    if n == 1 {
        let mut l = OVector::<f64, D>::zeros_generic(d, U1);
        l[0] = a[(0, 0)];
        return (l, v);
    }
    let scale = a.norm();
    for _sweep in 0..64 {
        let mut off = 0.0;
        for p in 0..n {
            for q in p + 1..n {
                off += a[(p, q)] * a[(p, q)];
            }
        }
        if off.sqrt() <= f64::EPSILON * 1e-2 * scale || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                // Rotation that zeroes a[p, q] (Golub and Van Loan, symmetric Schur).
                let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
                let t = if theta == 0.0 {
                    1.0
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                    v[(k, p)] = c * vkp - s * vkq;
                    v[(k, q)] = s * vkp + c * vkq;
                }
            }
        }
    }
    (a.diagonal(), v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SMatrix;

    #[test]
    fn reconstructs_and_is_orthonormal() {
        for n_case in 0..4 {
            let b =
                SMatrix::<f64, 6, 6>::from_fn(|r, c| ((r * 6 + c + n_case) as f64 * 0.91).sin());
            let m = b * b.transpose();
            let (l, v) = symmetric_eigen(m);
            let recon = v * SMatrix::from_diagonal(&l) * v.transpose();
            assert!((recon - m).abs().max() < 1e-13);
            assert!(
                (v.transpose() * v - SMatrix::<f64, 6, 6>::identity())
                    .abs()
                    .max()
                    < 1e-13
            );
            let nal = nalgebra::SymmetricEigen::new(m);
            let mut a: Vec<f64> = l.iter().copied().collect();
            let mut b: Vec<f64> = nal.eigenvalues.iter().copied().collect();
            a.sort_by(f64::total_cmp);
            b.sort_by(f64::total_cmp);
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() < 1e-13);
            }
        }
    }
}
