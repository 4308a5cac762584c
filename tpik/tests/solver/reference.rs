//! The solver against stacks solved by an independent reference implementation.

use nalgebra::{DMatrix, DVector, Dyn};
use serde::Deserialize;
use tandem_tpik::naive::{self, Level};
use tandem_tpik::{SolverParams, Stack};

#[derive(Deserialize)]
struct File {
    params: Params,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Params {
    lambda: f64,
    threshold: f64,
    eta: f64,
}

#[derive(Deserialize)]
struct Case {
    dof: usize,
    levels: Vec<RefLevel>,
    expected_ydot: Vec<f64>,
}

#[derive(Deserialize)]
struct RefLevel {
    activation: Vec<f64>,
    jacobian: Vec<Vec<f64>>,
    reference: Vec<f64>,
}

/// One reference case: dof, levels, expected ydot.
type RefCase = (usize, Vec<Level>, DVector<f64>);

fn load() -> (SolverParams, Vec<RefCase>) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/reference/icat_stacks.json"
    );
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let file: File = serde_json::from_str(&text).expect("reference JSON");
    let params = SolverParams {
        lambda: file.params.lambda,
        threshold: file.params.threshold,
        eta: file.params.eta,
    };
    let cases = file
        .cases
        .into_iter()
        .map(|c| {
            let levels = c
                .levels
                .into_iter()
                .map(|l| Level {
                    activation: DVector::from_vec(l.activation),
                    jacobian: DMatrix::from_row_iterator(
                        l.jacobian.len(),
                        c.dof,
                        l.jacobian.iter().flat_map(|r| r.iter().copied()),
                    ),
                    reference: DVector::from_vec(l.reference),
                })
                .collect();
            (c.dof, levels, DVector::from_vec(c.expected_ydot))
        })
        .collect();
    (params, cases)
}

fn max_diff(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn every_reference_stack_to_1e9() {
    let (params, cases) = load();
    assert!(cases.len() >= 4);
    for (k, (dof, levels, expected)) in cases.iter().enumerate() {
        let mut stack = Stack::with_dim(Dyn(*dof), params);
        for l in levels {
            stack.apply(&l.activation, &l.jacobian, &l.reference);
        }
        let ydot = stack.finish();
        let e = max_diff(&ydot, expected);
        assert!(
            e < 1e-9,
            "case {k}: eigen stack differs from reference by {e:e}"
        );

        let literal = naive::solve(*dof, levels, &params);
        let e = max_diff(&literal, expected);
        assert!(
            e < 1e-9,
            "case {k}: literal SVD form differs from reference by {e:e}"
        );
    }
}

#[test]
fn eigen_stack_equals_literal_svd_form_to_1e12() {
    let (params, cases) = load();
    for (k, (dof, levels, _)) in cases.iter().enumerate() {
        let mut stack = Stack::with_dim(Dyn(*dof), params);
        for l in levels {
            stack.apply(&l.activation, &l.jacobian, &l.reference);
        }
        let e = max_diff(&stack.finish(), &naive::solve(*dof, levels, &params));
        assert!(e < 1e-12, "case {k}: {e:e}");
    }
}

#[test]
fn fixed_size_stack_matches_dynamic() {
    let (params, cases) = load();
    let (_, levels, expected) = cases.iter().find(|c| c.0 == 7).expect("a 7-dof case");
    let mut stack = Stack::<nalgebra::Const<7>>::new(params);
    for l in levels {
        let j = nalgebra::OMatrix::<f64, Dyn, nalgebra::Const<7>>::from_row_iterator(
            l.jacobian.nrows(),
            l.jacobian.transpose().iter().copied(),
        );
        stack.apply(&l.activation, &j, &l.reference);
    }
    let ydot = DVector::from_column_slice(stack.finish().as_slice());
    assert!(max_diff(&ydot, expected) < 1e-9);
}
