//! `tandem soak`: lockstep launches of a mission, one after the other, with random kills and
//! stops across all processes, until the requested number of faults was injected. Reports
//! what was injected, detected and recovered, the worst hold latency and grasp stress, the
//! missions completed, the recorded ticks lost, and whether each run still equals the
//! uninterrupted simulation.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};

use anyhow::{bail, Context, Result};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use tandem_messages::Role;
use tandem_missions::Summary;
use tandem_runfiles::{deterministic_differences, FaultKind, FaultReport, LaunchSummary};
use tandem_runtime::Mode;

use super::sim::load;

#[derive(clap::Args)]
pub struct Args {
    /// Mission config (TOML).
    pub config: PathBuf,
    /// Faults to inject in total.
    #[arg(long, default_value_t = 100)]
    pub faults: usize,
    /// Faults per launch (at least 1 s of simulated time apart).
    #[arg(long, default_value_t = 4)]
    pub per_run: usize,
    /// Timing mode of the launches. Lockstep runs must also equal the uninterrupted
    /// simulation; real-time runs show real hold latencies.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
    /// Seed of the fault schedule (the same seed, the same schedule).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Where the runs go; `soak.json` holds the report. Default: runs/soak-<seed>/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Keep every run's directory (recordings included), not only those that failed.
    #[arg(long)]
    pub keep: bool,
}

/// Stop durations (s): the longest outlasts the default hang limit, so the supervisor
/// kills the stopped process and restarts it.
const STOPS_S: [f64; 4] = [0.05, 0.2, 0.5, 1.5];

/// The fault counts: at least one, and a schedule that fits in memory.
fn check_counts(args: &Args) -> Result<(), super::InputError> {
    if (1..=100_000).contains(&args.faults) && (1..=100).contains(&args.per_run) {
        return Ok(());
    }
    Err(super::InputError(format!(
        "--faults {} --per-run {}: expected 1 to 100000 faults, 1 to 100 per launch",
        args.faults, args.per_run
    )))
}

pub fn run(args: Args) -> Result<ExitCode> {
    let mission = load(&args.config, &[])?;
    check_counts(&args)?;
    let exe = std::env::current_exe().context("locating the tandem executable")?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/soak-{}", args.seed)));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;

    // The uninterrupted run every faulty one is compared with.
    let reference = out.join("reference.json");
    let status = Command::new(&exe)
        .arg("sim")
        .arg(&args.config)
        .arg("--summary-json")
        .arg(&reference)
        .stderr(Stdio::null())
        .status()?;
    if !status.success() {
        bail!("tandem sim {} failed", args.config.display());
    }
    let reference: Summary = tandem_runfiles::read(&reference, "tandem sim summary")?;
    let end_s = reference.sim_time_s;
    // Fault targets, in the order the seeded schedule draws from (kept: same seed, same
    // schedule as before).
    let topology = tandem_runtime::Topology::of(&mission);
    let mut processes = vec![Role::Plant, Role::Logger];
    if topology.has_coordinator() {
        processes.push(Role::Coordinator);
    }
    processes.extend(topology.controllers().cloned());
    let processes: Vec<String> = processes.iter().map(ToString::to_string).collect();

    let mut rng = StdRng::seed_from_u64(args.seed);
    let mut faults: Vec<SoakFault> = Vec::new();
    let mut runs: Vec<RunOutcome> = Vec::new();
    let bar = indicatif::ProgressBar::new(args.faults as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} faults {pos}/{len} [{bar:30}] {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    while faults.len() < args.faults {
        let n = args.per_run.min(args.faults - faults.len());
        let injections = schedule(&mut rng, n, &processes, end_s);
        let dir = out.join(format!("run-{:03}", runs.len()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut cmd = Command::new(&exe);
        cmd.arg("launch")
            .arg(&args.config)
            .arg("--run-dir")
            .arg(&dir);
        if args.mode == Mode::Realtime {
            cmd.args(["--mode", "realtime"]);
        }
        for i in &injections {
            cmd.arg("--inject").arg(i);
        }
        let result = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()?;
        let summary = LaunchSummary::read(&dir).ok();
        let lockstep = args.mode == Mode::Lockstep;
        let run = judge(
            &dir,
            lockstep.then_some(&reference),
            summary.as_ref(),
            result.success(),
            &injections,
        );
        for fault in summary.into_iter().flat_map(|s| s.faults) {
            faults.push(SoakFault {
                fault,
                run: runs.len(),
            });
        }
        let ok = run.ok();
        if ok && !args.keep {
            let _ = std::fs::remove_dir_all(&dir);
        }
        bar.inc(n as u64);
        bar.set_message(format!(
            "{} runs, {} completed",
            runs.len() + 1,
            runs.iter().filter(|r| r.completed).count() + usize::from(ok)
        ));
        runs.push(run);
    }
    bar.finish_and_clear();

    let report = report(&args, &faults, &runs);
    let path = out.join("soak.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)?;
    println!("{}", text(&report));
    println!("report: {}", path.display());
    Ok(if report.missions_completed == report.runs {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// `n` faults at least 1 s of simulated time apart, inside the mission.
fn schedule(rng: &mut StdRng, n: usize, processes: &[String], end_s: f64) -> Vec<String> {
    let (first, last) = (0.3, (end_s - 1.0).max(0.4));
    let mut times: Vec<f64> = Vec::with_capacity(n);
    while times.len() < n {
        let t: f64 = rng.random_range(first..last);
        if times.iter().all(|o| (o - t).abs() >= 1.0) || times.len() as f64 >= (last - first) {
            times.push(t);
        }
    }
    times.sort_by(f64::total_cmp);
    times
        .into_iter()
        .map(|t| {
            let target = &processes[rng.random_range(0..processes.len())];
            if rng.random_bool(0.6) {
                format!("kill:{target}@{t:.3}")
            } else {
                let d = STOPS_S[rng.random_range(0..STOPS_S.len())];
                format!("stop:{target}@{t:.3}+{d}")
            }
        })
        .collect()
}

/// One fault of the soak: what came of it, and in which run.
#[derive(Clone, Debug, Serialize)]
struct SoakFault {
    #[serde(flatten)]
    fault: FaultReport,
    run: usize,
}

/// One run's outcome: completed, equal to the simulation, recorded ticks lost.
#[derive(Clone, Debug, Serialize)]
struct RunOutcome {
    dir: PathBuf,
    injections: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    exited_ok: Option<bool>,
    completed: bool,
    /// Lockstep only (null in real time: it is not deterministic).
    equals_simulation: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ticks: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ticks_lost: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<&'static str>,
}

impl RunOutcome {
    /// Completed, and not different from the simulation.
    fn ok(&self) -> bool {
        self.completed && self.equals_simulation != Some(false)
    }
}

fn judge(
    dir: &Path,
    reference: Option<&Summary>,
    summary: Option<&LaunchSummary>,
    exited_ok: bool,
    injections: &[String],
) -> RunOutcome {
    let Some(s) = summary else {
        return RunOutcome {
            dir: dir.to_path_buf(),
            injections: injections.to_vec(),
            exited_ok: None,
            completed: false,
            equals_simulation: Some(false),
            ticks: None,
            ticks_lost: None,
            error: Some("no summary"),
        };
    };
    // Lockstep only: real time is not deterministic.
    let same = reference.map(|r| deterministic_differences(&s.summary, r).is_empty());
    // Every tick's state should be in the recording (segments of a restarted logger
    // together); what is missing was lost with a killed logger's unflushed buffer.
    let recorded = tandem_recording::Recording::read(dir)
        .map(|r| r.states.len() as u64)
        .unwrap_or(0);
    let expected = s.summary.ticks + 1;
    RunOutcome {
        dir: dir.to_path_buf(),
        injections: injections.to_vec(),
        exited_ok: Some(exited_ok),
        completed: s.summary.completed,
        equals_simulation: same,
        ticks: Some(expected),
        ticks_lost: Some(expected.saturating_sub(recorded)),
        error: None,
    }
}

/// `soak.json`.
#[derive(Clone, Debug, Serialize)]
struct Report {
    config: PathBuf,
    seed: u64,
    runs: usize,
    faults_injected: usize,
    kills: usize,
    stops: usize,
    detected: usize,
    recovered: usize,
    worst_ticks_until_detected: Option<f64>,
    worst_ticks_until_held: Option<f64>,
    worst_restart_ms: Option<f64>,
    worst_grasp_stress_m: Option<f64>,
    missions_completed: usize,
    mode: Mode,
    runs_equal_to_simulation: usize,
    ticks_recorded_lost: u64,
    ticks_total: u64,
    faults: Vec<SoakFault>,
    failed_runs: Vec<RunOutcome>,
}

fn report(args: &Args, faults: &[SoakFault], runs: &[RunOutcome]) -> Report {
    let count =
        |pred: &dyn Fn(&FaultReport) -> bool| faults.iter().filter(|f| pred(&f.fault)).count();
    let max_of = |value: &dyn Fn(&FaultReport) -> Option<f64>| {
        faults
            .iter()
            .filter_map(|f| value(&f.fault))
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
    };
    let by_kind = |kind: FaultKind| count(&|f| f.kind == kind);
    Report {
        config: args.config.clone(),
        seed: args.seed,
        runs: runs.len(),
        faults_injected: faults.len(),
        kills: by_kind(FaultKind::Kill),
        stops: by_kind(FaultKind::Stop),
        detected: count(&|f| f.ticks_until_detected.is_some()),
        recovered: count(&|f| f.restart_ms.is_some() && f.mission_completed),
        worst_ticks_until_detected: max_of(&|f| f.ticks_until_detected.map(|t| t as f64)),
        worst_ticks_until_held: max_of(&|f| f.ticks_until_held.map(|t| t as f64)),
        worst_restart_ms: max_of(&|f| f.restart_ms),
        worst_grasp_stress_m: max_of(&|f| Some(f.max_grasp_stress_m)),
        missions_completed: runs.iter().filter(|r| r.completed).count(),
        mode: args.mode,
        runs_equal_to_simulation: runs
            .iter()
            .filter(|r| r.equals_simulation == Some(true))
            .count(),
        ticks_recorded_lost: runs.iter().filter_map(|r| r.ticks_lost).sum(),
        ticks_total: runs.iter().filter_map(|r| r.ticks).sum(),
        faults: faults.to_vec(),
        failed_runs: runs.iter().filter(|r| !r.ok()).cloned().collect(),
    }
}

/// A value as JSON writes it (`null` when absent).
fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

fn text(r: &Report) -> String {
    format!(
        "soak of {} ({}, seed {}): {} runs, {} faults injected ({} kills, {} stops)\n\
         detected {}, recovered {}; worst: detection {} ticks, hold {} ticks, back in {} ms, grasp stress {} m\n\
         missions completed {}/{}, equal to the uninterrupted simulation {}/{}\n\
         recorded ticks lost {} of {}",
        r.config.display(),
        r.mode.as_str(),
        r.seed,
        r.runs,
        r.faults_injected,
        r.kills,
        r.stops,
        r.detected,
        r.recovered,
        json(&r.worst_ticks_until_detected),
        json(&r.worst_ticks_until_held),
        json(&r.worst_restart_ms),
        json(&r.worst_grasp_stress_m),
        r.missions_completed,
        r.runs,
        r.runs_equal_to_simulation,
        r.runs,
        r.ticks_recorded_lost,
        r.ticks_total,
    )
}
