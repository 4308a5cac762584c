//! `tandem replay`: re-runs the processes of a recorded run on the inputs they consumed
//! and compares what they send with what they sent (the `tandem-replay` library).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use tandem_missions::Mission;
use tandem_recording::MissionSource;
use tandem_replay::{ProcessReplay, Replayed, Survey};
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
    let outputs = if args.record.is_some() {
        tandem_replay::Outputs::Kept
    } else {
        tandem_replay::Outputs::Compared
    };
    let replayed = tandem_replay::replay(&args.input, &survey, &mission, &which, outputs)?;
    let replay_s = started.elapsed().as_secs_f64() - read_s;
    if let Some(out) = &args.record {
        write(out, &mission, &source, &args.overrides, &replayed)?;
    }
    let replays = &replayed.processes;
    let identical = replays.iter().all(|r| r.report.identical);
    if args.json {
        let reports: Vec<_> = replays.iter().map(|r| &r.report).collect();
        let doc = serde_json::json!({
            "processes": reports,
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
fn text(survey: &Survey, replays: &[ProcessReplay]) -> String {
    let mut lines = Vec::new();
    for r in replays.iter().map(|r| &r.report) {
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
    if let Some(cut) = replays.iter().find_map(|r| r.report.cut.as_ref()) {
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

/// `--record`: the replayed processes' outputs and everyone else's recorded messages.
fn write(
    out: &Path,
    mission: &Mission,
    source: &MissionSource,
    overrides: &[String],
    replayed: &Replayed,
) -> Result<()> {
    // Borrowed, not copied: a state is 9.6 KB.
    let mut msgs: Vec<Msg<'_>> = replayed
        .others
        .iter()
        .map(tandem_replay::Parsed::msg)
        .chain(
            replayed
                .processes
                .iter()
                .flat_map(|r| r.outputs.iter().map(|(_, m)| m.msg())),
        )
        .collect();
    msgs.sort_by_key(|m| m.header().tick);
    // The recorder stores the mission from a file: the recorded config's text.
    let config = std::env::temp_dir().join(format!("tandem-replay-{}.toml", std::process::id()));
    std::fs::write(&config, &source.text).with_context(|| config.display().to_string())?;
    let mut w = tandem_recording::Recorder::create(out, mission)?;
    let stored = w.config(&config, overrides);
    let _ = std::fs::remove_file(&config);
    stored?;
    for m in msgs {
        w.record(m)?;
    }
    w.finish()?;
    Ok(())
}
