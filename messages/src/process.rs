//! What every process of a run shares: its command-line arguments and its stop signal.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::bus::Run;

/// How the plant advances time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum Mode {
    /// Step as soon as every command of the tick is in: deterministic, as fast as possible.
    #[default]
    Lockstep,
    /// Step on absolute deadlines at the mission's rate, applying the newest commands.
    Realtime,
}

/// Arguments every process of a run takes (the supervisor passes them).
#[derive(Clone, Debug, clap::Args)]
pub struct RunArgs {
    /// Mission config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Config overrides, as for `tandem sim`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// The run's iceoryx2 prefix.
    #[arg(long)]
    pub run: String,
    /// The run's iceoryx2 root directory.
    #[arg(long)]
    pub run_root: PathBuf,
    /// Timing mode.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
}

impl RunArgs {
    /// The run these arguments name.
    pub fn run(&self) -> Run {
        Run::new(self.run.clone(), self.run_root.clone())
    }
}

/// Set when SIGINT or SIGTERM arrives; every loop polls it between waits.
pub fn stop_flag() -> std::io::Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&flag))?;
    signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&flag))?;
    Ok(flag)
}

/// Whether the flag is set.
pub fn stopping(flag: &AtomicBool) -> bool {
    flag.load(Ordering::Relaxed)
}
