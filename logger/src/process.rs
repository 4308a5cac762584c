//! `tandem logger`: the recorder process (normally started by `tandem launch`).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use tandem_missions::Mission;
use tandem_recording::resume::earlier_segments;
use tandem_recording::{Recorded, Recorder};
use tandem_runtime::{RunArgs, Topology};

use crate::Logger;

/// `tandem logger`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// The MCAP file to write; a restarted logger writes `<stem>.<n>.mcap` next to it.
    #[arg(long)]
    pub out: PathBuf,
}

/// The first path of `out`, `out.1`, `out.2`, ... that does not exist yet (a new segment
/// per logger start).
fn segment(out: &std::path::Path) -> PathBuf {
    if !out.exists() {
        return out.to_path_buf();
    }
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    (1..)
        .map(|n| out.with_file_name(format!("{stem}.{n}.mcap")))
        .find(|p| !p.exists())
        .expect("some segment is free")
}

/// Loads the mission, opens the next segment, and records until the run stops (or, when
/// the supervisor died, until the plant's last state: [`Logger::lingering`]).
pub fn run(args: Args) -> Result<ExitCode> {
    // First: until it is caught, the supervisor's death signal would end us unrecorded.
    let orphaned = tandem_runtime::rt::linger_flag()?;
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let path = segment(&args.out);
    let mut rec = Recorder::create(&path, &mission)?;
    rec.config(&args.run.config, &args.run.overrides)?;
    // A restarted logger: what its predecessors wrote is not written again.
    rec.resume(Recorded::read(&earlier_segments(&args.out, &path))?);
    tandem_runtime::run(
        Logger::new(rec, path).lingering(orphaned),
        &args.run,
        &Topology::of(&mission),
    )?;
    Ok(ExitCode::SUCCESS)
}
