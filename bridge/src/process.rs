//! `tandem bridge`: the bridge process of one host (started by `tandem launch --deploy`).
//! Wiring only: the bridge is a [`Bridge`] process on the runtime; the decisions are
//! [`Plan`], [`crate::Dedup`], [`crate::Recent`] and [`crate::wire`].

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use tandem_deploy::Deploy;
use tandem_missions::Mission;
use tandem_runtime::{RunArgs, Topology};

use crate::node::Bridge;
use crate::threads::{streams, Checks, Measured};
use crate::{Origin, Plan};

/// `tandem bridge`.
#[derive(clap::Args)]
pub struct Args {
    /// The run's arguments, as every process of it gets them.
    #[command(flatten)]
    pub run: RunArgs,
    /// The deployment file (which host runs what, the Zenoh endpoints).
    #[arg(long, value_name = "FILE")]
    pub deploy: PathBuf,
    /// This host's name in the deployment.
    #[arg(long, value_name = "NAME")]
    pub host: String,
    /// Where to write what it measured when it stops (`bridge.json`).
    #[arg(long, value_name = "FILE")]
    pub stats: Option<PathBuf>,
}

/// Loads the run, the deployment and this host's plan, then bridges until stopped.
pub fn run(args: Args) -> Result<ExitCode> {
    // Still the only thread: Zenoh's runtimes start with the session.
    crate::session::use_one_zenoh_thread();
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let deploy = Deploy::load(&args.deploy)?;
    let topology = Topology::of(&mission);
    let plan = Plan::of(&topology, &deploy, &args.host)?;
    let host = deploy
        .host(&args.host)
        .context("checked by the plan")?
        .clone();
    let measured = Measured {
        streams: streams(&plan, &topology, &deploy, &mission),
        duplicates: 0,
        misfits: 0,
        not_theirs: 0,
        file: args.stats.clone(),
        host: host.name.clone(),
    };
    let origins = (plan.peers.iter())
        .map(|p| Origin::of(&topology, &deploy, p))
        .collect::<Result<_, _>>()?;
    let checks = Checks {
        sizes: topology.sizes(),
        origins,
    };
    let bridge = Bridge::new(args.run.run(), plan, (deploy, host), (measured, checks));
    tandem_runtime::run(bridge, &args.run, &topology)?;
    Ok(ExitCode::SUCCESS)
}
