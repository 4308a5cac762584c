//! The command line of `tandem launch`.

use std::path::PathBuf;

use tandem_runtime::Mode;

/// `tandem launch`.
#[derive(clap::Args)]
pub struct Args {
    /// Mission config (TOML).
    pub config: PathBuf,
    /// Timing mode: lockstep (deterministic, as fast as possible) or realtime (absolute
    /// deadlines at the mission's rate).
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
    /// Where the run's files go (summary, recording, logs). Default: runs/<timestamp>/.
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// Override a config value (repeatable), as for `tandem sim`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Do not start the logger (no recording).
    #[arg(long)]
    pub no_record: bool,
    /// Fault injection (repeatable): `kill:PROCESS@T` sends SIGKILL to PROCESS (e.g.
    /// `controller.left`, `plant`) when the simulated time reaches T seconds;
    /// `stop:PROCESS@T+D` sends SIGSTOP at T, then SIGCONT after D seconds of wall time;
    /// `crashloop:PROCESS@T` kills it again at every restart from then on. The restart
    /// policy and the watchdogs are the config's `[faults]` values.
    #[arg(long, value_name = "kill:PROCESS@T")]
    pub inject: Vec<String>,
    /// Run across hosts (docs/DEPLOY.md): the deployment file says which host runs which
    /// processes and each host's Zenoh endpoints. Run `launch` on every host, with --host.
    #[arg(long, value_name = "FILE", requires = "host")]
    pub deploy: Option<PathBuf>,
    /// This host's name in the deployment: its supervisor starts its processes and its
    /// bridge (the `bridge` process of --inject).
    #[arg(long, value_name = "NAME", requires = "deploy")]
    pub host: Option<String>,
    /// Serve the run live to Foxglove: starts `tandem view` with the run, on ADDR:PORT
    /// (default 127.0.0.1:8765). It only reads: a lockstep run is not slowed.
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1,
          default_missing_value = tandem_view::DEFAULT_BIND, value_parser = tandem_view::bind_arg)]
    pub view: Option<String>,
    /// Who sees the run's shared memory: `private` gives the run its own /dev/shm in a
    /// mount namespace (no other process can open its services or take their slots;
    /// observers join it); `shared` puts it in the host's /dev/shm; `auto` is private
    /// where this user may make the namespace, shared (with a warning) elsewhere.
    #[arg(long, value_enum, default_value = "auto")]
    pub bus: BusScope,
    /// Observers the run makes room for at once (`tandem top`, `record`, `view`,
    /// third-party readers): each costs a subscriber slot, and shared memory in every
    /// publisher's pool (docs/BENCHMARKS.md).
    #[arg(long, value_name = "N", default_value_t = tandem_bus::limits::OBSERVERS as u16,
          value_parser = clap::value_parser!(u16).range(0..=64))]
    pub observers: u16,
}

/// Who sees the run's shared memory (`--bus`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BusScope {
    /// Private where permitted, shared elsewhere.
    Auto,
    /// The run's own /dev/shm, or an error.
    Private,
    /// The host's /dev/shm.
    Shared,
}
