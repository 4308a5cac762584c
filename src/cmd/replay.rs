//! `tandem replay`: re-runs the processes of a recorded run on the inputs they consumed
//! and compares what they send with what they sent (the `tandem-replay` library).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use tandem_missions::Mission;
use tandem_recording::MissionSource;
use tandem_replay::Outputs::{self, Compared};
use tandem_replay::{ProcessReport, Replayed, Survey};
use tandem_runtime::Msg;

use super::InputError;

#[derive(clap::Args)]
pub struct Args {
    /// A run directory of `tandem launch` (run.mcap and its segments) or an MCAP file.
    #[arg(value_name = "RUN_DIR|FILE.mcap")]
    pub input: PathBuf,
    /// Replay only this process (repeatable): `plant`, `controller.left`, `coordinator`
    /// [default: every one].
    #[arg(long = "process", value_name = "NAME")]
    pub processes: Vec<String>,
    /// Override a config value (repeatable), as for `tandem sim`: a what-if on the same
    /// inputs.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the replayed outputs (with the recorded messages of the processes not
    /// replayed) as MCAP, for `tandem plot`.
    #[arg(long, value_name = "OUT.mcap")]
    pub record: Option<PathBuf>,
}

/// An input error with its causes, `: ` between them.
fn input(e: &dyn std::error::Error) -> InputError {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text = format!("{text}: {s}");
        source = s.source();
    }
    InputError(text)
}

pub fn run(args: Args) -> Result<ExitCode> {
    let started = std::time::Instant::now();
    let stored = tandem_recording::read::stored_mission(&args.input).map_err(|e| input(&e))?;
    let Some(source) = stored else {
        return Err(InputError(format!(
            "{}: the recording does not carry its mission config (recorded by an older tandem)",
            args.input.display()
        ))
        .into());
    };
    let mission = source.mission(&args.overrides).map_err(|e| input(&e))?;
    let survey = tandem_replay::survey(&args.input, &mission).map_err(|e| input(&e))?;
    let read_s = started.elapsed().as_secs_f64();
    let which = tandem_replay::select(&mission, &args.processes).map_err(|e| input(&e))?;
    let replayed = match &args.record {
        None => tandem_replay::replay(&args.input, &survey, &mission, &which, Compared)?,
        Some(out) => record(out, &mission, &source, &args.overrides, |outputs| {
            tandem_replay::replay(&args.input, &survey, &mission, &which, outputs)
        })?,
    };
    let replay_s = started.elapsed().as_secs_f64() - read_s;
    let replays = &replayed.processes;
    let identical = replays.iter().all(|r| r.identical);
    if args.json {
        let doc = serde_json::json!({
            "processes": replays,
            "damaged_segments": survey.damaged,
            "timing": { "read_s": read_s, "replay_s": replay_s },
            "held": replayed.held,
        });
        super::print_stdout(&serde_json::to_string_pretty(&doc)?)?;
    } else {
        super::print_stdout(&text(&survey, replays))?;
    }
    Ok(ExitCode::from(if identical { 0 } else { 1 }))
}

/// The report in words: a line per process, then the recording's cut and damage.
fn text(survey: &Survey, replays: &[ProcessReport]) -> String {
    let mut lines = Vec::new();
    for r in replays {
        let lives = if r.lives == 1 { "life" } else { "lives" };
        let verdict = match &r.first_difference {
            None => "identical".to_string(),
            Some(d) => format!(
                "DIFFERS at tick {}: {} {}: recorded {}, replayed {}",
                d.tick, d.topic, d.field, d.recorded, d.replayed
            ),
        };
        lines.push(format!(
            "{:<18} {:>7} ticks, {} {lives}: {verdict}",
            r.process, r.ticks, r.lives
        ));
    }
    if let Some(cut) = replays.iter().find_map(|r| r.cut.as_ref()) {
        let segment = cut.segment.as_ref().map_or(String::new(), |s| {
            format!(
                " (the end of segment {}: the next one does not have them)",
                s.display()
            )
        });
        lines.push(format!(
            "replayed up to tick {} only: {}{segment}",
            cut.tick, cut.reason
        ));
    }
    for d in &survey.damaged {
        let end = d.last_state_tick.map_or_else(
            || "no state".to_string(),
            |t| format!("last state tick {t}"),
        );
        lines.push(format!(
            "segment {} is cut (a killed logger's): read up to the damage, {end}",
            d.file.display()
        ));
    }
    lines.join("\n")
}

/// `--record`: `replay` writes the replayed processes' outputs and everyone else's
/// recorded messages to `out` as it goes; the file is removed if it fails.
fn record(
    out: &Path,
    mission: &Mission,
    source: &MissionSource,
    overrides: &[String],
    replay: impl FnOnce(Outputs<'_>) -> Result<Replayed, tandem_replay::ReplayError>,
) -> Result<Replayed> {
    // The recorder stores the mission from a file: the recorded config's text.
    let config = std::env::temp_dir().join(format!("tandem-replay-{}.toml", std::process::id()));
    std::fs::write(&config, &source.text).with_context(|| config.display().to_string())?;
    let mut w = tandem_recording::Recorder::create(out, mission)?;
    let stored = w.config(&config, overrides);
    let _ = std::fs::remove_file(&config);
    stored?;
    let mut write = |m: Msg<'_>| -> tandem_replay::Written { Ok(w.record(m)?) };
    let replayed = replay(Outputs::Written(&mut write));
    let finished = replayed.map_err(anyhow::Error::from).and_then(|r| {
        w.finish()?;
        Ok(r)
    });
    if finished.is_err() {
        let _ = std::fs::remove_file(out);
    }
    finished
}
