//! Symmetric eigen-decomposition of small fixed-size matrices.
//!
//! Householder reduction to tridiagonal form (the reflections accumulated into the
//! eigenvector matrix as they are made), then the implicit QL iteration with a Wilkinson
//! shift, each plane rotation applied to the eigenvector columns. The textbook algorithm on
//! plain arrays of a size known at compile time: no allocation, no views, no generic
//! dimension machinery, which is where a general-purpose decomposition spends much of its
//! time on the `n <= 16` matrices of a priority stack.

/// The largest matrix [`symmetric_eigen`] takes.
pub const MAX: usize = 16;

/// A square matrix of at most [`MAX`] rows, in the leading rows and columns.
pub type Square = [[f64; MAX]; MAX];

/// Eigenvalues and eigenvectors of the symmetric `n x n` matrix in the leading block of `a`
/// (both halves are read: pass a symmetric matrix), `n <= MAX`. Returns `(l, v)` with
/// `v[i]` (its first `n` entries) the unit eigenvector of `l[i]`, unsorted, or `None` if the
/// QL iteration did not converge (not seen in practice; the caller falls back to another
/// decomposition).
pub fn symmetric_eigen(a: &Square, n: usize) -> Option<([f64; MAX], Square)> {
    let mut l = [0.0; MAX];
    let mut v = [[0.0; MAX]; MAX];
    macro_rules! sizes {
        ($($k:literal)*) => {
            match n {
                $($k => decompose::<$k>(a, &mut l, &mut v),)*
                _ => panic!("symmetric_eigen takes at most {MAX} rows, not {n}"),
            }
        };
    }
    let converged = sizes!(0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
    converged.then_some((l, v))
}

/// [`symmetric_eigen`] at the compile-time size `N`, which lets every loop be unrolled and
/// bounds-checked away; false if the iteration did not converge.
#[allow(clippy::needless_range_loop)] // index loops over several arrays at once read best
fn decompose<const N: usize>(input: &Square, l_out: &mut [f64; MAX], v_out: &mut Square) -> bool {
    let n = N;
    let mut a = [[0.0; N]; N];
    for (row, input) in a.iter_mut().zip(input) {
        row.copy_from_slice(&input[..N]);
    }
    // v[c] is column c of the orthogonal matrix accumulated so far.
    let mut v = [[0.0; N]; N];
    for (i, col) in v.iter_mut().enumerate() {
        col[i] = 1.0;
    }
    // d: the diagonal; e[i]: the element coupling i and i + 1 (e[n - 1] = 0).
    let mut d = [0.0; N];
    let mut e = [0.0; N];
    if n == 0 {
        return true;
    }
    for k in 0..n.saturating_sub(2) {
        let x0 = a[k + 1][k];
        let mut tail2 = 0.0;
        for i in k + 2..n {
            tail2 += a[i][k] * a[i][k];
        }
        if tail2 == 0.0 {
            e[k] = x0; // the column is already tridiagonal
            continue;
        }
        // The reflection H = I - beta u u^T that maps a[k+1.., k] to alpha e_1.
        let norm = (x0 * x0 + tail2).sqrt();
        let alpha = if x0 > 0.0 { -norm } else { norm };
        let mut u = [0.0; N];
        u[k + 1] = x0 - alpha;
        for i in k + 2..n {
            u[i] = a[i][k];
        }
        let beta = 2.0 / (u[k + 1] * u[k + 1] + tail2);
        // The trailing block becomes H A H = A - u w^T - w u^T, w = p - (beta u.p / 2) u.
        let mut p = [0.0; N];
        let mut up = 0.0;
        for i in k + 1..n {
            let mut s = 0.0;
            for j in k + 1..n {
                s += a[i][j] * u[j];
            }
            p[i] = beta * s;
            up += u[i] * p[i];
        }
        let half = 0.5 * beta * up;
        for i in k + 1..n {
            p[i] -= half * u[i];
        }
        for i in k + 1..n {
            for j in k + 1..n {
                a[i][j] -= u[i] * p[j] + p[i] * u[j];
            }
        }
        e[k] = alpha;
        // V <- V H.
        for r in 0..n {
            let mut s = 0.0;
            for j in k + 1..n {
                s += v[j][r] * u[j];
            }
            s *= beta;
            for j in k + 1..n {
                v[j][r] -= s * u[j];
            }
        }
    }
    for i in 0..n {
        d[i] = a[i][i];
    }
    if n >= 2 {
        e[n - 2] = a[n - 1][n - 2];
    }
    e[n - 1] = 0.0;
    if !ql(&mut d, &mut e, &mut v) {
        return false;
    }
    l_out[..N].copy_from_slice(&d);
    for (out, v) in v_out.iter_mut().zip(&v) {
        out[..N].copy_from_slice(v);
    }
    true
}

/// The implicit QL iteration on the tridiagonal `(d, e)`, rotating the columns of `v`.
/// False if some eigenvalue needed more than 60 iterations.
fn ql<const N: usize>(d: &mut [f64; N], e: &mut [f64; N], v: &mut [[f64; N]; N]) -> bool {
    let n = N;
    for l in 0..n {
        let mut iterations = 0;
        loop {
            // The first negligible coupling at or after l ends the unreduced block l..=m.
            let mut m = l;
            while m + 1 < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * dd {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            iterations += 1;
            if iterations > 60 {
                return false;
            }
            // Wilkinson shift from the leading 2 x 2 block.
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = (g * g + 1.0).sqrt();
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut deflated = false;
            for i in (l..m).rev() {
                let f = s * e[i];
                let b = c * e[i];
                r = (f * f + g * g).sqrt();
                e[i + 1] = r;
                if r == 0.0 {
                    // The rotation would be undefined: the block splits here.
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    deflated = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                let (lo, hi) = v.split_at_mut(i + 1);
                let (vi, vi1) = (&mut lo[i], &mut hi[0]);
                for k in 0..n {
                    let f = vi1[k];
                    vi1[k] = s * vi[k] + c * f;
                    vi[k] = c * vi[k] - s * f;
                }
            }
            if deflated {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check<const N: usize>(a: [[f64; N]; N]) {
        let mut big = [[0.0; MAX]; MAX];
        for i in 0..N {
            big[i][..N].copy_from_slice(&a[i]);
        }
        let (l, v) = symmetric_eigen(&big, N).expect("converges");
        let scale = a
            .iter()
            .flatten()
            .fold(0.0f64, |m, x| m.max(x.abs()))
            .max(1e-300);
        for i in 0..N {
            for j in 0..N {
                let recon: f64 = (0..N).map(|k| v[k][i] * l[k] * v[k][j]).sum();
                assert!(
                    (recon - a[i][j]).abs() <= 1e-13 * scale,
                    "N {N} ({i}, {j}): {recon} vs {}",
                    a[i][j]
                );
                let dot: f64 = (0..N).map(|k| v[i][k] * v[j][k]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((dot - want).abs() <= 1e-13, "N {N} not orthonormal");
            }
        }
        let nal = nalgebra::DMatrix::from_fn(N, N, |i, j| a[i][j]).symmetric_eigenvalues();
        let mut x: Vec<f64> = l[..N].to_vec();
        let mut y: Vec<f64> = nal.iter().copied().collect();
        x.sort_by(f64::total_cmp);
        y.sort_by(f64::total_cmp);
        for (x, y) in x.iter().zip(&y) {
            assert!((x - y).abs() <= 1e-13 * scale, "N {N}: {x} vs {y}");
        }
    }

    fn cases<const N: usize>() {
        for seed in 0..6 {
            let b: [[f64; N]; N] = std::array::from_fn(|r| {
                std::array::from_fn(|c| ((r * 17 + c * 5 + seed * 3) as f64 * 0.731).sin())
            });
            // Dense symmetric (indefinite), B^T B of rank `seed % N` rows, diagonal.
            check::<N>(std::array::from_fn(|i| {
                std::array::from_fn(|j| b[i][j] + b[j][i])
            }));
            let rows = seed % N.max(1);
            check::<N>(std::array::from_fn(|i| {
                std::array::from_fn(|j| (0..rows).map(|r| b[r][i] * b[r][j]).sum())
            }));
            check::<N>(std::array::from_fn(|i| {
                std::array::from_fn(|j| if i == j { b[i][0] } else { 0.0 })
            }));
        }
        check::<N>([[0.0; N]; N]);
        check::<N>(std::array::from_fn(|i| {
            std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 })
        }));
        check::<N>([[1.0; N]; N]);
    }

    #[test]
    fn reconstructs_orthonormal_and_agrees_with_nalgebra() {
        cases::<1>();
        cases::<2>();
        cases::<3>();
        cases::<5>();
        cases::<6>();
        cases::<7>();
        cases::<8>();
        cases::<13>();
        cases::<16>();
    }
}
