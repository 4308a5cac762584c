//! The `N > 2` path against the definition it solves: `blkdiag(H_k) (I - pinv(C) C) z`,
//! `z = [xhat; ..; xhat]`, with `C` (block row `k` = `[0 .. H_k  -H_{k+1} .. 0]`) through
//! a dense SVD, as the coordinator computed it until 2026-12-23 (cubic in the arms).

use nalgebra::{DMatrix, DVector, SMatrix, SVD};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use tandem_coordinator::{
    cooperate, object_projector, ArmRequest, CoordinatorParams, Twist, NULLSPACE_EPS,
};
use tandem_missions::tasks::realizable_projector;

type M6 = SMatrix<f64, 6, 6>;

/// Each arm's feasible twist by the dense SVD of `C`.
fn by_the_svd_of_c(arms: &[ArmRequest], xhat: &Twist) -> Vec<Twist> {
    let n = arms.len();
    let mut c = DMatrix::<f64>::zeros(6 * (n - 1), 6 * n);
    for k in 0..n - 1 {
        c.view_mut((6 * k, 6 * k), (6, 6)).copy_from(&arms[k].h);
        c.view_mut((6 * k, 6 * (k + 1)), (6, 6))
            .copy_from(&(-arms[k + 1].h));
    }
    let mut z = DVector::<f64>::zeros(6 * n);
    for k in 0..n {
        z.rows_mut(6 * k, 6).copy_from(xhat);
    }
    let svd = SVD::new(c, false, true);
    let v_t = svd.v_t.unwrap();
    let coeffs = &v_t * &z;
    for (i, &s) in svd.singular_values.iter().enumerate() {
        if s > NULLSPACE_EPS {
            z.axpy(-coeffs[i], &v_t.row(i).transpose(), 1.0);
        }
    }
    (0..n)
        .map(|k| arms[k].h * z.fixed_rows::<6>(6 * k))
        .collect()
}

fn jacobian(rng: &mut StdRng) -> SMatrix<f64, 6, 7> {
    SMatrix::from_fn(|_, _| rng.random_range(-1.0..1.0))
}

/// An arm's `H` of one of the kinds the controllers send: full rank (a well-conditioned
/// arm), rank 5 (a singular one, course scheme), or with soft eigenvalues between 0 and 1
/// (ours, near a singularity).
fn projector(rng: &mut StdRng, kind: usize) -> M6 {
    let mut j = jacobian(rng);
    match kind {
        0 => object_projector(&j),
        1 => {
            let row = j.row(0) * 0.3 - j.row(2) * 0.7;
            j.set_row(5, &row);
            object_projector(&j)
        }
        _ => {
            // Shrink one direction so its Gram eigenvalue lies in the damping band.
            let row = j.row(0) * 0.4 + j.row(5) * 0.03;
            j.set_row(5, &row);
            realizable_projector(&j, 1e-3)
        }
    }
}

#[test]
fn n_arms_equal_the_svd_of_the_constraint() {
    let mut rng = StdRng::seed_from_u64(26);
    let params = CoordinatorParams::default();
    let (mut worst, mut residual): (f64, [f64; 2]) = (0.0, [0.0; 2]);
    for trial in 0..300 {
        let n = 3 + trial % 14;
        let mix = trial % 4;
        let arms: Vec<ArmRequest> = (0..n)
            .map(|k| {
                let kind = if mix == 3 { k % 3 } else { mix };
                ArmRequest {
                    xdot_nc: Twist::from_fn(|_, _| rng.random_range(-1.0..1.0)),
                    xref: Twist::from_fn(|_, _| rng.random_range(-1.0..1.0)),
                    h: projector(&mut rng, kind),
                    implied_object: nalgebra::Isometry3::identity(),
                }
            })
            .collect();
        let mut w = vec![0.0; n];
        let mut xt = vec![Twist::zeros(); n];
        let xhat = cooperate(&params, &arms, &mut w, &mut xt);
        let want = by_the_svd_of_c(&arms, &xhat);
        for (k, (got, want)) in xt.iter().zip(&want).enumerate() {
            let d = (got - want).norm();
            worst = worst.max(d);
            assert!(
                d <= 1e-9 * (1.0 + xhat.norm()),
                "trial {trial} ({n} arms, kind {mix}), arm {k}: {got:?} against {want:?}"
            );
            // Exact projectors: each twist is one the arm produces (H x = x), by both.
            if mix < 2 {
                let h = &arms[k].h;
                residual[0] = residual[0].max((h * got - got).norm());
                residual[1] = residual[1].max((h * want - want).norm());
            }
        }
    }
    eprintln!(
        "largest difference from the SVD of C: {worst:e}; largest |H x - x| (exact \
         projectors): {:e} here, {:e} by the SVD",
        residual[0], residual[1]
    );
    assert!(residual[0] <= 1e-9, "{residual:?}");
}
