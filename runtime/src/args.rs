//! The command-line arguments every process of a run takes (the supervisor passes them).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use tandem_bus::Run;

/// How the plant advances time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Step as soon as every command of the tick is in: deterministic, as fast as possible.
    #[default]
    Lockstep,
    /// Step on absolute deadlines at the mission's rate, applying the newest commands.
    Realtime,
}

impl Mode {
    /// The name on the command line and in files.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

/// Arguments every process of a run takes.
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

    /// The same arguments as command-line words, for a child process.
    pub fn to_argv(&self) -> Vec<String> {
        let mut v = vec![
            "--config".into(),
            self.config.display().to_string(),
            "--run".into(),
            self.run.clone(),
            "--run-root".into(),
            self.run_root.display().to_string(),
            "--mode".into(),
            self.mode.as_str().into(),
        ];
        for o in &self.overrides {
            v.push("--set".into());
            v.push(o.clone());
        }
        v
    }
}
