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
    let mut a = [[0.0; N]; N];
    for (row, input) in a.iter_mut().zip(input) {
        row.copy_from_slice(&input[..N]);
    }
    if N == 0 {
        return true;
    }
    // v[c] is column c of the orthogonal matrix accumulated so far.
    let mut v = [[0.0; N]; N];
    for (i, col) in v.iter_mut().enumerate() {
        col[i] = 1.0;
    }
    let mut d = [0.0; N];
    let mut e = [0.0; N];
    tridiagonalize(&mut a, &mut e, |k, u, beta| {
        // V <- V H.
        for r in 0..N {
            let mut s = 0.0;
            for j in k + 1..N {
                s += v[j][r] * u[j];
            }
            s *= beta;
            for j in k + 1..N {
                v[j][r] -= s * u[j];
            }
        }
    });
    for i in 0..N {
        d[i] = a[i][i];
    }
    let converged = ql_rotations(&mut d, &mut e, |i, c, s| {
        let (lo, hi) = v.split_at_mut(i + 1);
        let (vi, vi1) = (&mut lo[i], &mut hi[0]);
        for k in 0..N {
            let f = vi1[k];
            vi1[k] = s * vi[k] + c * f;
            vi[k] = c * vi[k] - s * f;
        }
    });
    if !converged {
        return false;
    }
    l_out[..N].copy_from_slice(&d);
    for (out, v) in v_out.iter_mut().zip(&v) {
        out[..N].copy_from_slice(v);
    }
    true
}

/// Householder reduction of the symmetric `a` to tridiagonal form, in place (its diagonal
/// is then `T`'s), `e[i]` the element coupling `i` and `i + 1` (`e[N - 1] = 0`).
/// `reflection(k, u, beta)` is called for each reflection `H_k = I - beta u u^T` made
/// (`u` zero outside `k + 1..N`), in order: `A = H_0 H_1 ... T ... H_1 H_0`.
#[allow(clippy::needless_range_loop)] // index loops over several arrays at once read best
fn tridiagonalize<const N: usize>(
    a: &mut [[f64; N]; N],
    e: &mut [f64; N],
    mut reflection: impl FnMut(usize, &[f64; N], f64),
) {
    for k in 0..N.saturating_sub(2) {
        let x0 = a[k + 1][k];
        let mut tail2 = 0.0;
        for i in k + 2..N {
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
        for i in k + 2..N {
            u[i] = a[i][k];
        }
        let beta = 2.0 / (u[k + 1] * u[k + 1] + tail2);
        // The trailing block becomes H A H = A - u w^T - w u^T, w = p - (beta u.p / 2) u.
        let mut p = [0.0; N];
        let mut up = 0.0;
        for i in k + 1..N {
            let mut s = 0.0;
            for j in k + 1..N {
                s += a[i][j] * u[j];
            }
            p[i] = beta * s;
            up += u[i] * p[i];
        }
        let half = 0.5 * beta * up;
        for i in k + 1..N {
            p[i] -= half * u[i];
        }
        for i in k + 1..N {
            for j in k + 1..N {
                a[i][j] -= u[i] * p[j] + p[i] * u[j];
            }
        }
        e[k] = alpha;
        reflection(k, &u, beta);
    }
    if N >= 2 {
        e[N - 2] = a[N - 1][N - 2];
    }
    if N >= 1 {
        e[N - 1] = 0.0;
    }
}

/// The implicit QL iteration on the tridiagonal `(d, e)`: `d` becomes the eigenvalues.
/// `rotation(i, c, s)` is called for each plane rotation made, in order; the eigenvector
/// matrix `Z` of `T` is their product, each acting on columns `i, i + 1` as
/// `(z_i, z_i+1) <- (c z_i - s z_i+1, s z_i + c z_i+1)`. False if some eigenvalue needed
/// more than 60 iterations.
fn ql_rotations<const N: usize>(
    d: &mut [f64; N],
    e: &mut [f64; N],
    mut rotation: impl FnMut(usize, f64, f64),
) -> bool {
    // A coupling is negligible next to its two diagonal entries or to the whole matrix
    // (EISPACK's test): rounding already perturbs every eigenvalue by about eps |T|, and
    // without the second test tiny eigenvalues of a rank-deficient matrix take many
    // iterations to resolve to no real gain in accuracy.
    let norm = (0..N).fold(0.0f64, |m, i| m.max(d[i].abs() + e[i].abs()));
    for l in 0..N {
        let mut iterations = 0;
        loop {
            // The first negligible coupling at or after l ends the unreduced block l..=m.
            let mut m = l;
            while m + 1 < N {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * dd.max(norm) {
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
                rotation(i, c, s);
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

/// `F(A) x = sum_i f(l_i) v_i (v_i . x)` over the eigenpairs `(l_i, v_i)` of the symmetric
/// `n x n` leading block of `a`, `n <= MAX`, without forming the eigenvectors.
///
/// With `A = H T H^T` (the Householder reflections) and `T = Z L Z^T` (the QL rotations),
/// `F(A) x = H Z f(L) Z^T H^T x`: the reflections and rotations are applied to the vector
/// only, `O(n)` per rotation instead of the `O(n)` per rotation *and row* of accumulating
/// the eigenvector matrix. `None` if the iteration did not converge.
pub fn spectral_apply(
    a: &Square,
    n: usize,
    x: &[f64; MAX],
    f: &dyn Fn(f64) -> f64,
) -> Option<[f64; MAX]> {
    let mut out = [0.0; MAX];
    macro_rules! sizes {
        ($($k:literal)*) => {
            match n {
                $($k => apply_fixed::<$k>(a, x, f, &mut out),)*
                _ => panic!("spectral_apply takes at most {MAX} rows, not {n}"),
            }
        };
    }
    let converged = sizes!(0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
    converged.then_some(out)
}

/// [`spectral_apply`] at the compile-time size `N`.
#[allow(clippy::needless_range_loop)] // index loops over several arrays at once read best
fn apply_fixed<const N: usize>(
    input: &Square,
    x: &[f64; MAX],
    f: &dyn Fn(f64) -> f64,
    out: &mut [f64; MAX],
) -> bool {
    let mut a = [[0.0; N]; N];
    for (row, input) in a.iter_mut().zip(input) {
        row.copy_from_slice(&input[..N]);
    }
    let mut y = [0.0; N];
    y.copy_from_slice(&x[..N]);
    if N == 0 {
        return true;
    }
    // The reflections: reflectors[k] = u (zero where unused), betas[k] (0: no reflection).
    let mut reflectors = [[0.0; N]; N];
    let mut betas = [0.0; N];
    let mut d = [0.0; N];
    let mut e = [0.0; N];
    tridiagonalize(&mut a, &mut e, |k, u, beta| {
        reflectors[k] = *u;
        betas[k] = beta;
    });
    for i in 0..N {
        d[i] = a[i][i];
    }
    // y = H^T x = H_last ... H_0 x: H_0 first.
    for k in 0..N {
        reflect(&mut y, &reflectors[k], betas[k]);
    }
    // Room for 2 N^2 rotations (about N^2 are made), sized by N.
    let mut planes = [[[0u8; N]; N]; 2];
    let mut cosines = [[[0.0; N]; N]; 2];
    let mut sines = [[[0.0; N]; N]; 2];
    let (planes, cosines, sines) = (
        planes.as_flattened_mut().as_flattened_mut(),
        cosines.as_flattened_mut().as_flattened_mut(),
        sines.as_flattened_mut().as_flattened_mut(),
    );
    let capacity = planes.len();
    let mut count = 0;
    let mut overflow = false;
    let converged = ql_rotations(&mut d, &mut e, |i, c, s| {
        // y = G^T y as each rotation is made; recorded for Z (reverse order) below.
        let (yi, yi1) = (y[i], y[i + 1]);
        y[i] = c * yi - s * yi1;
        y[i + 1] = s * yi + c * yi1;
        if count < capacity {
            planes[count] = i as u8;
            cosines[count] = c;
            sines[count] = s;
            count += 1;
        } else {
            overflow = true;
        }
    });
    if !converged || overflow {
        return false;
    }
    for i in 0..N {
        y[i] *= f(d[i]);
    }
    // Z y, the last rotation first.
    for r in (0..count).rev() {
        let (i, c, s) = (planes[r] as usize, cosines[r], sines[r]);
        let (yi, yi1) = (y[i], y[i + 1]);
        y[i] = c * yi + s * yi1;
        y[i + 1] = c * yi1 - s * yi;
    }
    // H y = H_0 ... H_last y: H_last first.
    for k in (0..N).rev() {
        reflect(&mut y, &reflectors[k], betas[k]);
    }
    out[..N].copy_from_slice(&y);
    true
}

/// `y = (I - beta u u^T) y`.
fn reflect<const N: usize>(y: &mut [f64; N], u: &[f64; N], beta: f64) {
    if beta != 0.0 {
        let s = beta * u.iter().zip(y.iter()).map(|(u, y)| u * y).sum::<f64>();
        for (y, u) in y.iter_mut().zip(u) {
            *y -= s * u;
        }
    }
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
        // spectral_apply: F(A) x for F(l) = l is A x; a damped reciprocal as the
        // decomposition gives it.
        let mut x = [0.0; MAX];
        for (i, x) in x.iter_mut().enumerate().take(N) {
            *x = (i as f64 * 1.3 + 0.2).cos();
        }
        let ax = spectral_apply(&big, N, &x, &|l| l).expect("converges");
        let damped = |l: f64| l / (l * l + 1e-4);
        let fx = spectral_apply(&big, N, &x, &damped).expect("converges");
        for i in 0..N {
            let want: f64 = (0..N).map(|j| a[i][j] * x[j]).sum();
            assert!(
                (ax[i] - want).abs() <= 1e-13 * scale * N as f64,
                "N {N}: A x"
            );
            let want: f64 = (0..N)
                .map(|k| damped(l[k]) * v[k][i] * (0..N).map(|j| v[k][j] * x[j]).sum::<f64>())
                .sum();
            assert!(
                (fx[i] - want).abs() <= 1e-10 * want.abs().max(1.0),
                "N {N}: F(A) x"
            );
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
    fn reconstructs_orthonormal_applies_and_agrees_with_nalgebra() {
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
