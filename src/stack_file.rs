//! The stack file of `tandem solve`: one task-priority stack as JSON, in the format of a
//! case of `tests/data/reference/icat_stacks.json`, checked before anything is sized by it.

use nalgebra::{DMatrix, DVector};
use serde::Deserialize;
use tandem_tpik::SolverParams;

/// The most degrees of freedom of a stack. The solver's last step is cubic in them: with
/// one level of three rows, `tandem solve` took 36 ms at 256 and 2 s at 1,024; the largest
/// shipped stack has 14.
pub const MAX_DOF: usize = 256;

/// A stack file that cannot be solved: what is wrong and where, as one line.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct StackFileError(pub String);

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StackFile {
    dof: usize,
    levels: Vec<LevelFile>,
    #[serde(default)]
    params: Option<ParamsFile>,
    /// Accepted so that reference cases can be fed as they are.
    #[serde(default)]
    #[allow(dead_code)]
    expected_ydot: Option<serde_json::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LevelFile {
    activation: Vec<f64>,
    jacobian: Vec<Vec<f64>>,
    reference: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamsFile {
    lambda: Option<f64>,
    threshold: Option<f64>,
    eta: Option<f64>,
}

/// One level of a stack, sized and checked.
pub struct Level {
    /// One activation per row.
    pub activation: DVector<f64>,
    /// Rows by `dof`.
    pub jacobian: DMatrix<f64>,
    /// One reference per row.
    pub reference: DVector<f64>,
}

/// The stack of `text` (named `name` in errors): its dof, levels and solver parameters.
pub fn parse(text: &str, name: &str) -> Result<(usize, Vec<Level>, SolverParams), StackFileError> {
    let file: StackFile =
        serde_json::from_str(text).map_err(|e| StackFileError(format!("{name}: {e}")))?;
    if !(1..=MAX_DOF).contains(&file.dof) {
        return Err(StackFileError(format!(
            "{name}: dof is {}: expected 1 to {MAX_DOF}",
            file.dof
        )));
    }
    let mut params = SolverParams::default();
    if let Some(p) = file.params {
        for (key, value, slot) in [
            ("lambda", p.lambda, &mut params.lambda),
            ("threshold", p.threshold, &mut params.threshold),
            ("eta", p.eta, &mut params.eta),
        ] {
            if let Some(v) = value {
                if !v.is_finite() || v < 0.0 {
                    return Err(StackFileError(format!(
                        "{name}: params.{key} = {v}: expected a finite number >= 0"
                    )));
                }
                *slot = v;
            }
        }
    }
    let dof = file.dof;
    let mut levels = Vec::with_capacity(file.levels.len());
    for (k, l) in file.levels.into_iter().enumerate() {
        let rows = l.jacobian.len();
        let at = |what: &str| format!("{name}: level {k}: {what}");
        if rows == 0 {
            return Err(StackFileError(at("jacobian has no rows")));
        }
        for (r, row) in l.jacobian.iter().enumerate() {
            if row.len() != dof {
                return Err(StackFileError(at(&format!(
                    "jacobian row {r} has {} columns, expected dof = {dof}",
                    row.len()
                ))));
            }
        }
        if l.activation.len() != rows {
            return Err(StackFileError(at(&format!(
                "activation has {} entries, expected {rows} (one per jacobian row)",
                l.activation.len()
            ))));
        }
        if l.reference.len() != rows {
            return Err(StackFileError(at(&format!(
                "reference has {} entries, expected {rows} (one per jacobian row)",
                l.reference.len()
            ))));
        }
        // serde_json rejects NaN literals already; this guards numbers that overflow to inf.
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(&l.activation) || !finite(&l.reference) || !l.jacobian.iter().all(|r| finite(r))
        {
            return Err(StackFileError(at("contains a non-finite number")));
        }
        levels.push(Level {
            activation: DVector::from_vec(l.activation),
            jacobian: DMatrix::from_row_iterator(rows, dof, l.jacobian.into_iter().flatten()),
            reference: DVector::from_vec(l.reference),
        });
    }
    Ok((dof, levels, params))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        parse(text, "t.json").err().expect("must fail").0
    }

    #[test]
    fn malformed_stacks_name_the_level_and_sizes() {
        let ragged = r#"{"dof":2,"levels":[{"activation":[1],"jacobian":[[1,0]],"reference":[0]},
            {"activation":[1,1],"jacobian":[[1,0],[1]],"reference":[0,0]}]}"#;
        assert_eq!(
            err(ragged),
            "t.json: level 1: jacobian row 1 has 1 columns, expected dof = 2"
        );
        let act = r#"{"dof":2,"levels":[{"activation":[1,1],"jacobian":[[1,0]],"reference":[0]}]}"#;
        assert!(err(act).contains("level 0: activation has 2 entries, expected 1"));
        let dof = r#"{"dof":3,"levels":[{"activation":[1],"jacobian":[[1,0]],"reference":[0]}]}"#;
        assert!(err(dof).contains("level 0: jacobian row 0 has 2 columns, expected dof = 3"));
        let nan = r#"{"dof":1,"levels":[{"activation":[1],"jacobian":[[NaN]],"reference":[0]}]}"#;
        assert!(err(nan).starts_with("t.json: "));
        let inf = r#"{"dof":1,"levels":[{"activation":[1],"jacobian":[[1e999]],"reference":[0]}]}"#;
        assert!(err(inf).starts_with("t.json"));
        let huge = r#"{"dof":1000000000000,"levels":[]}"#;
        assert_eq!(err(huge), "t.json: dof is 1000000000000: expected 1 to 256");
        let unknown = r#"{"dof":1,"levels":[],"extra":1}"#;
        assert!(err(unknown).contains("unknown field `extra`"));
    }
}
