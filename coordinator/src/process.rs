//! `tandem coordinator`: the coordinator process (normally started by `tandem launch`).
//! Wiring only: the behaviour is [`CoordinatorNode`].

use std::process::ExitCode;

use anyhow::{Context, Result};
use tandem_missions::Mission;
use tandem_runtime::{RunArgs, Topology};

use crate::CoordinatorNode;

/// `tandem coordinator`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
}

/// Loads the mission and runs its coordinator until the run stops.
pub fn run(args: Args) -> Result<ExitCode> {
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let node = CoordinatorNode::new(&mission, args.run.mode);
    tandem_runtime::run(node, &args.run, &Topology::of(&mission)).context("coordinator")?;
    Ok(ExitCode::SUCCESS)
}
