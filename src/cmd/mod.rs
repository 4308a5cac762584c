//! Subcommands. Each exposes `Args` (clap) and `run`.

use std::process::ExitCode;

pub mod abi;
pub mod join;
pub mod kin;
pub mod plot;
pub mod record;
pub mod replay;
pub mod sim;
pub mod soak;
pub mod solve;
pub mod top;
pub mod view;
mod view_play;

/// Bad input from the user (a malformed file or argument): exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Exit 2 for input errors, 1 for anything else.
pub fn exit_code_of(err: &anyhow::Error) -> ExitCode {
    if err.downcast_ref::<InputError>().is_some()
        || err.downcast_ref::<tandem_missions::ConfigError>().is_some()
    {
        ExitCode::from(2)
    } else {
        ExitCode::from(1)
    }
}

/// A flag's seconds as a duration: finite, above 0 and at most a year (a deadline from
/// now must not overflow the clock), or an input error naming the flag.
pub fn seconds(flag: &str, s: f64) -> Result<std::time::Duration, InputError> {
    const YEAR_S: f64 = 365.0 * 86_400.0;
    if s.is_finite() && s > 0.0 && s <= YEAR_S {
        return Ok(std::time::Duration::from_secs_f64(s));
    }
    Err(InputError(format!(
        "{flag} {s}: expected a number of seconds > 0 and at most {YEAR_S} (a year)"
    )))
}

/// The arguments of an observer (`top`, `record`) of the run `info` names: no real-time
/// priority in either mode.
pub fn observer_args(info: &tandem_runfiles::RunInfo) -> tandem_runtime::RunArgs {
    tandem_runtime::RunArgs {
        config: info.config.clone(),
        overrides: info.overrides.clone(),
        run: info.prefix.clone(),
        run_root: info.root.clone(),
        mode: tandem_runtime::Mode::Lockstep,
    }
}

/// The run of `run` (a run directory, or its run.json) if it is running, or an input
/// error saying why not: no run.json there, a run.json that does not read, a run whose
/// iceoryx2 root is gone. The observers (`top`, `record`, `view`, `join`) join only a
/// running run, and come into its namespace when it has one.
pub fn running(run: &std::path::Path) -> anyhow::Result<tandem_runfiles::RunInfo> {
    use tandem_runfiles::RunInfo;
    let file = if run.is_file() {
        run.to_path_buf()
    } else {
        run.join(RunInfo::FILE)
    };
    if !file.is_file() {
        return Err(InputError(format!(
            "{}: no running run (not a run directory of tandem launch: no {})",
            run.display(),
            RunInfo::FILE
        ))
        .into());
    }
    let info = RunInfo::read(&file).map_err(|e| InputError(with_cause(&e)))?;
    // A run with its own /dev/shm: into its namespace first (before any thread starts).
    if let Some(namespace) = info.namespace {
        namespace
            .join()
            .map_err(|e| InputError(format!("{}: {}", run.display(), with_cause(&e))))?;
    }
    match std::fs::metadata(&info.root) {
        Ok(m) if m.is_dir() => Ok(info),
        Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => Err(InputError(format!(
            "{}: the run's root {} is not this user's to open ({e}): the run belongs to \
             another OS user",
            run.display(),
            info.root.display()
        ))
        .into()),
        _ => Err(InputError(format!(
            "{}: the run is not running (its root {} is gone)",
            run.display(),
            info.root.display()
        ))
        .into()),
    }
}

/// `e` and its source, on one line.
fn with_cause(e: &dyn std::error::Error) -> String {
    match e.source() {
        Some(s) => format!("{e}: {s}"),
        None => e.to_string(),
    }
}

/// Reads a file, or standard input for `-`.
pub fn read_input(path: &str) -> anyhow::Result<String> {
    use anyhow::Context;
    if path == "-" {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut std::io::stdin(), &mut s)
            .context("reading standard input")?;
        Ok(s)
    } else {
        std::fs::read_to_string(path).map_err(|e| InputError(format!("{path}: {e}")).into())
    }
}

/// Prints a line to stdout; a closed pipe (`tandem ... | head`) is not an error.
pub fn print_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}
