//! Properties of the priority stack that make it a hierarchy.

use nalgebra::{Const, SMatrix, SVector};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use tandem_tpik::{SolverParams, Stack};

type V7 = SVector<f64, 7>;

fn random<const R: usize, const C: usize>(rng: &mut StdRng) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|_, _| rng.random_range(-1.0..1.0))
}

fn solve(levels: &[(&[f64], &[f64], &[f64])]) -> V7 {
    let mut stack = Stack::<Const<7>>::new(SolverParams::default());
    for (a, j, x) in levels {
        let a = nalgebra::DVector::from_column_slice(a);
        let j = nalgebra::OMatrix::<f64, nalgebra::Dyn, Const<7>>::from_row_slice(j);
        let x = nalgebra::DVector::from_column_slice(x);
        stack.apply(&a, &j, &x);
    }
    stack.finish()
}

fn rows(m: &SMatrix<f64, 3, 7>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}

#[test]
fn feasible_top_level_is_met_exactly() {
    let mut rng = StdRng::seed_from_u64(1);
    for _ in 0..20 {
        let j1: SMatrix<f64, 3, 7> = random(&mut rng);
        let x1: SVector<f64, 3> = random(&mut rng);
        let j2: SMatrix<f64, 3, 7> = random(&mut rng);
        let x2: SVector<f64, 3> = random(&mut rng);
        let ydot = solve(&[
            (&[1.0; 3], &rows(&j1), x1.as_slice()),
            (&[1.0; 3], &rows(&j2), x2.as_slice()),
        ]);
        let err = (j1 * ydot - x1).norm();
        assert!(err < 1e-9, "top level residual {err:e}");
    }
}

#[test]
fn lower_level_acts_only_in_the_null_space_of_higher_ones() {
    let mut rng = StdRng::seed_from_u64(2);
    for _ in 0..20 {
        let j1: SMatrix<f64, 3, 7> = random(&mut rng);
        let x1: SVector<f64, 3> = random(&mut rng);
        let j2: SMatrix<f64, 3, 7> = random(&mut rng);
        let x2: SVector<f64, 3> = random::<3, 1>(&mut rng) * 5.0;
        let alone = solve(&[(&[1.0; 3], &rows(&j1), x1.as_slice())]);
        let both = solve(&[
            (&[1.0; 3], &rows(&j1), x1.as_slice()),
            (&[1.0; 3], &rows(&j2), x2.as_slice()),
        ]);
        assert!(
            (both - alone).norm() > 1e-3,
            "the lower level must do something"
        );
        let leak = (j1 * (both - alone)).norm();
        assert!(
            leak < 1e-9,
            "lower level disturbed the higher one by {leak:e}"
        );
        // With 7 - 3 = 4 free dimensions, a 3-row lower level is feasible too.
        // The regularization damps Gram eigenvalues below the threshold (0.01), that is
        // singular values of J2 restricted to the null space below 0.1: only check the
        // well-conditioned cases.
        let projected =
            j2 * (SMatrix::<f64, 7, 7>::identity() - j1.pseudo_inverse(1e-12).unwrap() * j1);
        if projected.singular_values().min() > 0.2 {
            assert!((j2 * both - x2).norm() < 1e-6);
        }
    }
}

#[test]
fn a_level_with_zero_activation_changes_nothing() {
    let mut rng = StdRng::seed_from_u64(3);
    let j1: SMatrix<f64, 3, 7> = random(&mut rng);
    let j2: SMatrix<f64, 3, 7> = random(&mut rng);
    let x1 = [0.3, -0.2, 0.1];
    let x2 = [1.0, 2.0, 3.0];
    let without = solve(&[(&[1.0; 3], &rows(&j1), &x1)]);
    let zero_first = solve(&[(&[0.0; 3], &rows(&j2), &x2), (&[1.0; 3], &rows(&j1), &x1)]);
    let zero_last = solve(&[(&[1.0; 3], &rows(&j1), &x1), (&[0.0; 3], &rows(&j2), &x2)]);
    assert_eq!(without, zero_first);
    assert_eq!(without, zero_last);
}

#[test]
fn ydot_is_continuous_as_an_activation_rises() {
    let mut rng = StdRng::seed_from_u64(4);
    let j1: SMatrix<f64, 3, 7> = random(&mut rng);
    let j2: SMatrix<f64, 3, 7> = random(&mut rng);
    let x1 = [0.5, -0.5, 0.2];
    let x2 = [0.4, 0.1, -0.3];
    let steps = 2_000;
    let mut prev = solve(&[(&[0.0; 3], &rows(&j1), &x1), (&[1.0; 3], &rows(&j2), &x2)]);
    let last = solve(&[(&[1.0; 3], &rows(&j1), &x1), (&[1.0; 3], &rows(&j2), &x2)]);
    let span = (last - prev).norm();
    assert!(span > 0.1, "activating the top level must change ydot");
    let mut worst: f64 = 0.0;
    for k in 1..=steps {
        let a = k as f64 / steps as f64;
        let now = solve(&[(&[a, a, a], &rows(&j1), &x1), (&[1.0; 3], &rows(&j2), &x2)]);
        worst = worst.max((now - prev).norm());
        prev = now;
    }
    // A jump would show as one step carrying a sizeable part of the whole change.
    assert!(
        worst < 0.01 * span,
        "largest step {worst:e} of a total change {span:e}"
    );
}

#[test]
fn partial_activation_of_one_row_only_weights_that_row() {
    // A = diag(1, 0): only the first row is a task; the second row must be ignored.
    let j = [
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ];
    let ydot = solve(&[(&[1.0, 0.0], &j, &[0.7, 5.0])]);
    assert!((ydot[0] - 0.7).abs() < 1e-9);
    assert!(ydot[1].abs() < 1e-12);
}
