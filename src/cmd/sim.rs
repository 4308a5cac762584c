//! `tandem sim`: one mission, in one process, deterministic, as fast as the machine allows.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use tandem::sim::Simulation;
use tandem_messages::topics::{Msg, PHASE, PLANT_STATE};
use tandem_missions::Mission;

use super::InputError;

#[derive(clap::Args)]
pub struct Args {
    /// Mission config (TOML).
    pub config: PathBuf,
    /// Write the run's summary as JSON.
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
    /// Override a config value: `--set tasks.align.gain=0.8` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Record every message to an MCAP file (the channels `tandem launch` records).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
}

/// Loads a mission, turning config errors into input errors (exit 2).
pub fn load(config: &std::path::Path, overrides: &[String]) -> Result<Mission> {
    Mission::load(config, overrides).map_err(|e| InputError(e.to_string()).into())
}

pub fn run(args: Args) -> Result<ExitCode> {
    let mission = load(&args.config, &args.overrides)?;
    let max_ticks = mission.max_ticks();
    let dt = mission.dt;
    let names: Vec<String> = mission.actions.iter().map(|a| a.name.clone()).collect();
    let mut recorder = match &args.record {
        Some(path) => {
            let mut rec = tandem_recording::Recorder::create(path, &mission)?;
            rec.config(&args.config, &args.overrides)?;
            Some(rec)
        }
        None => None,
    };
    let mut sim = Simulation::new(mission).map_err(|e| InputError(e.to_string()))?;
    let mut record_error: Option<anyhow::Error> = None;

    let bar = ProgressBar::new(max_ticks);
    bar.set_style(
        ProgressStyle::with_template("{spinner} t = {msg} [{bar:30}] {percent}% ({per_sec})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let mut action = 0;
    let summary = sim.run_messages(|m| {
        if let Some(rec) = recorder.as_mut() {
            if let Err(e) = record(rec, m) {
                record_error.get_or_insert(e);
            }
        }
        if let Some(p) = PHASE.payload(m) {
            action = p.action as usize;
        }
        let Some(s) = PLANT_STATE.payload(m) else {
            return;
        };
        let k = s.header.tick;
        if k % 200 == 0 {
            bar.set_position(k);
            let name = names.get(action).map_or("", String::as_str);
            bar.set_message(format!("{:7.2} s  {name}", k as f64 * dt));
        }
    })?;
    bar.finish_and_clear();
    if let Some(e) = record_error {
        return Err(e.context("recording"));
    }
    if let Some(rec) = recorder {
        rec.finish()?;
    }

    let text = serde_json::to_string_pretty(&summary)?;
    if let Some(path) = &args.summary_json {
        std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
    }
    eprintln!(
        "{}: {} in {:.2} s simulated ({} ticks); actions: {}",
        summary.mission,
        if summary.completed {
            "completed"
        } else {
            "NOT completed"
        },
        summary.sim_time_s,
        summary.ticks,
        summary
            .actions
            .iter()
            .map(|a| format!("{}@{:.2}s", a.name, a.start_s))
            .collect::<Vec<_>>()
            .join(" -> ")
    );
    Ok(if summary.completed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn record(rec: &mut tandem_recording::Recorder, m: Msg<'_>) -> Result<()> {
    rec.record(m)?;
    Ok(())
}
