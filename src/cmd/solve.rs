//! `tandem solve`: one stack in, `{"ydot": [...]}` out.

use std::process::ExitCode;

use anyhow::Result;
use nalgebra::{DMatrix, DVector, Dyn};
use serde::Deserialize;
use serde_json::json;
use tandem_tpik::{SolverParams, Stack};

use super::{read_input, InputError};

#[derive(clap::Args)]
pub struct Args {
    /// Stack file in the format of a case of tests/data/reference/icat_stacks.json, or - for stdin.
    pub file: String,
    /// Per level: whether it acted, effective rank, residual, and control space denied to lower levels.
    #[arg(long)]
    pub explain: bool,
}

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

struct Level {
    activation: DVector<f64>,
    jacobian: DMatrix<f64>,
    reference: DVector<f64>,
}

fn parse(text: &str, name: &str) -> Result<(usize, Vec<Level>, SolverParams), InputError> {
    let file: StackFile =
        serde_json::from_str(text).map_err(|e| InputError(format!("{name}: {e}")))?;
    if file.dof == 0 {
        return Err(InputError(format!("{name}: dof must be at least 1")));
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
                    return Err(InputError(format!(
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
            return Err(InputError(at("jacobian has no rows")));
        }
        for (r, row) in l.jacobian.iter().enumerate() {
            if row.len() != dof {
                return Err(InputError(at(&format!(
                    "jacobian row {r} has {} columns, expected dof = {dof}",
                    row.len()
                ))));
            }
        }
        if l.activation.len() != rows {
            return Err(InputError(at(&format!(
                "activation has {} entries, expected {rows} (one per jacobian row)",
                l.activation.len()
            ))));
        }
        if l.reference.len() != rows {
            return Err(InputError(at(&format!(
                "reference has {} entries, expected {rows} (one per jacobian row)",
                l.reference.len()
            ))));
        }
        // serde_json rejects NaN literals already; this guards numbers that overflow to inf.
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(&l.activation) || !finite(&l.reference) || !l.jacobian.iter().all(|r| finite(r))
        {
            return Err(InputError(at("contains a non-finite number")));
        }
        levels.push(Level {
            activation: DVector::from_vec(l.activation),
            jacobian: DMatrix::from_row_iterator(rows, dof, l.jacobian.into_iter().flatten()),
            reference: DVector::from_vec(l.reference),
        });
    }
    Ok((dof, levels, params))
}

pub fn run(args: Args) -> Result<ExitCode> {
    let text = read_input(&args.file)?;
    let name = if args.file == "-" {
        "<stdin>"
    } else {
        args.file.as_str()
    };
    let (dof, levels, params) = parse(&text, name)?;
    let mut stack = Stack::with_dim(Dyn(dof), params);
    let mut reports = Vec::new();
    for level in &levels {
        let rank = args
            .explain
            .then(|| stack.explain_level(&level.activation, &level.jacobian));
        let free_before = stack.free_dimensions();
        let applied = stack.apply(&level.activation, &level.jacobian, &level.reference);
        if args.explain {
            let own = &level.jacobian * stack.rho() - &level.reference;
            reports.push((
                rank.unwrap_or(0),
                applied,
                free_before,
                stack.free_dimensions(),
                own.norm(),
            ));
        }
    }
    let ydot = stack.finish();
    let mut out = json!({ "ydot": ydot.as_slice() });
    if args.explain {
        let explained: Vec<_> = levels
            .iter()
            .zip(&reports)
            .enumerate()
            .map(|(k, (level, &(rank, applied, before, after, own)))| {
                let residual = &level.jacobian * &ydot - &level.reference;
                json!({
                    "level": k,
                    "applied": applied,
                    "effective_rank": rank,
                    "residual": residual.as_slice(),
                    "residual_norm": residual.norm(),
                    "residual_norm_after_level": own,
                    "free_dof_before": before,
                    "free_dof_after": after,
                    "dof_denied_to_lower_levels": before - after,
                })
            })
            .collect();
        out["levels"] = json!(explained);
    }
    super::print_stdout(&serde_json::to_string_pretty(&out)?)?;
    Ok(ExitCode::SUCCESS)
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
        let unknown = r#"{"dof":1,"levels":[],"extra":1}"#;
        assert!(err(unknown).contains("unknown field `extra`"));
    }
}
