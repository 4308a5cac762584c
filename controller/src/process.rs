//! `tandem controller`: one robot's controller process (normally started by `tandem
//! launch`). Wiring only: the behaviour is [`ControllerNode`].

use std::process::ExitCode;

use anyhow::{Context, Result};
use tandem_missions::Mission;
use tandem_runtime::{RunArgs, Topology};

use crate::ControllerNode;

/// `tandem controller`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// The robot this controller commands, or `central` for the one controller of a
    /// central mission.
    #[arg(long)]
    pub robot: String,
}

/// Loads the mission, builds the controller of `--robot`, and runs it until the run stops.
pub fn run(args: Args) -> Result<ExitCode> {
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let node = ControllerNode::new(&mission, &args.robot, args.run.mode)?;
    tandem_runtime::run(node, &args.run, &Topology::of(&mission))
        .with_context(|| format!("controller.{}", args.robot))?;
    Ok(ExitCode::SUCCESS)
}
