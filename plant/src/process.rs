//! `tandem plant`: the plant process (normally started by `tandem launch`); see
//! [`PlantNode`].

use std::process::ExitCode;

use anyhow::Result;
use tandem_missions::Mission;
use tandem_runtime::{RunArgs, Topology};

use crate::{PlantNode, PlantOptions};

/// `tandem plant`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// A restart: resume from the state the supervisor kept of the dead plant (its
    /// checkpoint) instead of the mission's initial state.
    #[arg(long)]
    pub resume: bool,
    /// Lockstep: stay within a few ticks of the logger so that the recording is complete
    /// (a silent logger stops pacing after the watchdog).
    #[arg(long)]
    pub paced_by_logger: bool,
}

/// Loads the mission and runs the plant until the mission ends or a stop signal comes.
pub fn run(args: Args) -> Result<ExitCode> {
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let topology = Topology::of(&mission);
    let node = PlantNode::new(
        &mission,
        PlantOptions {
            mode: args.run.mode,
            resume: args.resume,
            paced_by_logger: args.paced_by_logger,
            timed: true,
        },
    )?;
    tandem_runtime::run(node, &args.run, &topology)?;
    Ok(ExitCode::SUCCESS)
}
