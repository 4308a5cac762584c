//! `tandem launch`: the supervisor of a run.
//!
//! It creates every iceoryx2 service of the run before any child starts (and holds them),
//! starts the logger, the coordinator, the controllers and the plant in that order, each
//! after the previous one reported ready, forwards their output, shows a status line, and
//! when the plant reports the run finished (or on SIGINT/SIGTERM) stops them in order,
//! writes `summary.json` and removes every file of the run from `/dev/shm` and the
//! iceoryx2 root. If the supervisor itself dies, the kernel signals every child and they
//! stop in order (see `child`); the next launch removes what the dead run left.
//!
//! The policy decides ([`policy`], [`inject`]: pure); `supervise` carries it out, with the
//! children's command lines from `argv`, the status line from `status`, and at the stop the
//! summary and the exit code from `summary` (pure). The files are `tandem_runfiles`'.

mod args;
mod argv;
mod child;
pub mod inject;
mod on_host;
mod plant_host;
pub mod policy;
mod run_dir;
mod scope;
mod status;
mod summary;
mod supervise;
mod usage;
mod watch;

use std::process::ExitCode;

use anyhow::{Context, Result};
use tandem_bus::{remove_stale_runs, Run};
use tandem_missions::Mission;
use tandem_runtime::{Mode, Topology};

pub use args::{Args, BusScope};
use on_host::OnHost;
use run_dir::default_run_dir;
use supervise::{faults_of, supervise, What};

/// `tandem launch`: runs the mission as processes, then removes the run's files.
pub fn run(args: Args) -> Result<ExitCode> {
    let exe = std::env::current_exe().context("locating the tandem executable")?;
    let load = match args.mode {
        Mode::Realtime => Mission::load_realtime,
        Mode::Lockstep => Mission::load,
    };
    let mission = load(&args.config, &args.overrides)?;
    let config = std::fs::canonicalize(&args.config)
        .with_context(|| format!("{}", args.config.display()))?;
    let mut overrides = args.overrides.clone();
    if args.mode == Mode::Realtime {
        // Real time integrates at the real-time rate.
        overrides.push(format!("mission.dt={}", 1.0 / mission.rate_hz));
    }
    let mission = load(&config, &overrides)?;
    let on_host = OnHost::of(&args, &mission)?;
    let faults = faults_of(&args, &mission, on_host.as_ref())?;
    let run_dir = args.run_dir.clone().unwrap_or_else(default_run_dir);
    std::fs::create_dir_all(&run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let run_dir = std::fs::canonicalize(&run_dir)?;
    // Where every run's iceoryx2 root is made (below).
    let roots = std::env::temp_dir().join("tandem");
    let stale = remove_stale_runs(&roots);
    if stale > 0 {
        eprintln!("[supervisor] removed {stale} files of earlier runs whose supervisor is gone");
    }
    std::fs::create_dir_all(&roots).with_context(|| format!("creating {}", roots.display()))?;
    let namespace = scope::enter(args.bus, &roots, &run_dir)?;
    // A short root: iceoryx2 puts unix sockets there, and their paths are limited to 108 bytes.
    let prefix = Run::fresh_prefix();
    let limits = Topology::of(&mission).limits(usize::from(args.observers));
    let run = Run::new(prefix.clone(), roots.join(&prefix)).with_limits(limits);
    let result = supervise(
        &args,
        &exe,
        &config,
        &overrides,
        What {
            mission: &mission,
            on_host: on_host.as_ref(),
            faults: &faults,
            namespace,
        },
        &run,
        &run_dir,
    );
    // Whatever happened, nothing of the run stays in /dev/shm or the iceoryx2 root.
    if let Err(e) = run.remove_files() {
        eprintln!("[supervisor] cleaning up the run's files: {e}");
    }
    result
}
