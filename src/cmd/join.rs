//! `tandem join RUN_DIR -- COMMAND...`: runs a third-party client (a Python reader of
//! docs/ABI.md, `iox2`, a debugger) inside a running run's namespace, where its services
//! are. A run that shares the host's /dev/shm needs no joining: the command runs as is.

use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::InputError;

#[derive(clap::Args)]
pub struct Args {
    /// A running `tandem launch`'s run directory (or its run.json).
    pub run: PathBuf,
    /// The command and its arguments (after `--`).
    #[arg(last = true, required = true, value_name = "COMMAND")]
    pub command: Vec<OsString>,
}

pub fn run(args: Args) -> Result<ExitCode> {
    super::running(&args.run)?;
    let (program, rest) = args.command.split_first().expect("required by clap");
    // exec returns only on failure.
    let err = std::process::Command::new(program).args(rest).exec();
    Err(InputError(format!("{}: {err}", program.to_string_lossy())).into())
}
