//! `tandem solve`: one stack in, `{"ydot": [...]}` out.

use std::process::ExitCode;

use anyhow::Result;
use nalgebra::Dyn;
use serde_json::json;
use tandem::stack_file::parse;
use tandem_tpik::Stack;

use super::{read_input, InputError};

#[derive(clap::Args)]
pub struct Args {
    /// Stack file in the format of a case of tests/data/reference/icat_stacks.json, or - for stdin.
    pub file: String,
    /// Per level: whether it acted, effective rank, residual, and control space denied to lower levels.
    #[arg(long)]
    pub explain: bool,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let text = read_input(&args.file)?;
    let name = if args.file == "-" {
        "<stdin>"
    } else {
        args.file.as_str()
    };
    let (dof, levels, params) = parse(&text, name).map_err(|e| InputError(e.0))?;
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
