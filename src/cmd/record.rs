//! `tandem record`: attaches a recorder to a running stack, as an observer (it never paces
//! or disturbs the run), until the run ends, Ctrl-C, or `--duration`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use tandem_logger::observe::StatusFn;
use tandem_logger::{Logger, Observe, RecordStatus};
use tandem_missions::Mission;
use tandem_recording::{Recorder, TopicFilter};
use tandem_runtime::Topology;

use super::seconds;

/// `tandem record`.
#[derive(clap::Args)]
pub struct Args {
    /// The run directory of a running `tandem launch` (it holds run.json).
    #[arg(value_name = "RUN_DIR")]
    pub run_dir: PathBuf,
    /// The MCAP file to write [default: RUN_DIR/record-<n>.mcap, the first free n].
    #[arg(long, value_name = "FILE.mcap")]
    pub out: Option<PathBuf>,
    /// Record only the topics matching one of these globs (`/plant/*`; `*` any characters,
    /// `?` one) [default: every topic].
    #[arg(long, value_name = "PATTERN", num_args = 1..)]
    pub topics: Vec<String>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
}

/// `RUN_DIR/record-<n>.mcap`, the first that does not exist.
fn default_out(run_dir: &Path) -> PathBuf {
    (1..)
        .map(|n| run_dir.join(format!("record-{n}.mcap")))
        .find(|p| !p.exists())
        .expect("some n is free")
}

fn status_line() -> (ProgressBar, StatusFn) {
    let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
    bar.set_style(ProgressStyle::with_template("{spinner} {msg}").expect("a valid template"));
    let shown = bar.clone();
    let update = Box::new(move |s: &RecordStatus| {
        let behind = if s.dropped > 0 {
            format!(", {} states dropped", s.dropped)
        } else {
            String::new()
        };
        let text = format!(
            "{} messages, {:.1} MB, {} topics, {:.1} s{behind}",
            s.messages,
            s.bytes as f64 / 1e6,
            s.topics,
            s.seconds
        );
        if s.done {
            // The last status stays, on its own line like what follows it.
            shown.finish_and_clear();
            eprintln!("{text}");
        } else {
            shown.set_message(text);
            shown.tick();
        }
    });
    (bar, update)
}

/// Attaches to the run of `RUN_DIR` and records it.
pub fn run(args: Args) -> Result<ExitCode> {
    let info = super::running(&args.run_dir)?;
    let duration = args
        .duration
        .map(|s| seconds("--duration", s))
        .transpose()?;
    let mission = Mission::load(&info.config, &info.overrides)?;
    let path = args.out.unwrap_or_else(|| default_out(&args.run_dir));
    let mut rec = Recorder::create_filtered(&path, &mission, TopicFilter::new(args.topics))?;
    rec.config(&info.config, &info.overrides)?;
    eprintln!("recording run {} to {}", info.prefix, path.display());
    let (bar, status) = status_line();
    let opts = Observe {
        name: format!("record{}", std::process::id()),
        root: info.root.clone(),
        duration,
        status: Some(status),
    };
    let run = super::observer_args(&info);
    let result = tandem_runtime::run(
        Logger::observer(rec, path, opts),
        &run,
        &Topology::of(&mission),
    );
    bar.finish_and_clear();
    result?;
    Ok(ExitCode::SUCCESS)
}
