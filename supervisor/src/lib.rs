//! `tandem launch`: the supervisor of a run.
//!
//! It creates every iceoryx2 service of the run before any child starts (and holds them),
//! starts the logger, the coordinator, the controllers and the plant in that order, each
//! after the previous one reported ready, forwards their output, shows a status line, and
//! when the plant reports the run finished (or on SIGINT/SIGTERM) stops them in order,
//! writes `summary.json` and removes every file of the run from `/dev/shm` and the
//! iceoryx2 root.

mod child;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use serde_json::json;
use tandem_messages::bus::{
    remove_stale_runs, Bus, Run, EVENTS, PHASE, PLANT_STATE, STATUS, TIMING,
};
use tandem_messages::process::{stop_flag, stopping, Mode};
use tandem_messages::{ControllerStatus, EventKind, MissionPhase, PlantState, PlantTiming};
use tandem_missions::{Mission, Summary};

use child::Child;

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
    /// Fault injection: `kill:PROCESS@T` sends SIGKILL to PROCESS (e.g. `controller.left`)
    /// when the simulated time reaches T seconds; `crashloop:PROCESS@T` kills it again at
    /// every restart from then on (repeatable).
    #[arg(long, value_name = "kill:PROCESS@T")]
    pub inject: Vec<String>,
    /// Restart policy: give up after this many restarts of one process within the window.
    #[arg(long, default_value_t = 5)]
    pub max_restarts: usize,
    /// Restart policy: the window of `--max-restarts` (s).
    #[arg(long, default_value_t = 10.0)]
    pub restart_window_s: f64,
}

/// One `--inject` fault and what came of it.
struct Injection {
    spec: String,
    kind: String,
    target: String,
    at_s: f64,
    /// When it fired: wall clock and monotonic stamp.
    done_at: Option<(Instant, u64)>,
    /// The plant's tick at the kill.
    kill_tick: Option<u64>,
    restart_ms: Option<f64>,
    ticks_until_held: Option<u64>,
    max_stress_m: f64,
}

fn parse_injection(spec: &str) -> Result<Injection> {
    let bad = || {
        anyhow::anyhow!(
            "--inject {spec}: expected kill:PROCESS@SECONDS, e.g. kill:controller.left@4.0"
        )
    };
    let (kind, rest) = spec.split_once(':').ok_or_else(bad)?;
    let (target, at) = rest.split_once('@').ok_or_else(bad)?;
    if kind != "kill" && kind != "crashloop" {
        bail!("--inject {spec}: expected `kill` (once) or `crashloop` (every start from then on)");
    }
    let at_s: f64 = at.parse().map_err(|_| bad())?;
    Ok(Injection {
        spec: spec.to_string(),
        kind: kind.into(),
        target: target.into(),
        at_s,
        done_at: None,
        kill_tick: None,
        restart_ms: None,
        ticks_until_held: None,
        max_stress_m: 0.0,
    })
}

fn default_run_dir() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    PathBuf::from(format!(
        "runs/{y:04}{m:02}{d:02}-{:02}{:02}{:02}-{}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        std::process::id()
    ))
}

/// What the supervisor keeps of the messages.
#[derive(Default)]
struct Latest {
    state: Option<PlantState>,
    phase: Option<MissionPhase>,
    statuses: Vec<Option<ControllerStatus>>,
    timing: Option<PlantTiming>,
    faults: u64,
    /// The plant reported the end of the run.
    finished: bool,
    /// The states of the last drain, oldest first.
    new_states: Vec<PlantState>,
    /// Stamp of the first plant state seen (the loop's start).
    first_state_ns: Option<u64>,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let exe = std::env::current_exe().context("locating the tandem executable")?;
    let mission = Mission::load(&args.config, &args.overrides)?;
    let config = std::fs::canonicalize(&args.config)
        .with_context(|| format!("{}", args.config.display()))?;
    let mut overrides = args.overrides.clone();
    if args.mode == Mode::Realtime {
        // Real time integrates at the real-time rate.
        overrides.push(format!("mission.dt={}", 1.0 / mission.rate_hz));
    }
    let mission = Mission::load(&config, &overrides)?;
    let run_dir = args.run_dir.clone().unwrap_or_else(default_run_dir);
    std::fs::create_dir_all(&run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let run_dir = std::fs::canonicalize(&run_dir)?;
    let stale = remove_stale_runs();
    if stale > 0 {
        eprintln!("[supervisor] removed {stale} files of earlier runs whose supervisor is gone");
    }
    // A short root: iceoryx2 puts unix sockets there, and their paths are limited to 108 bytes.
    let prefix = Run::fresh_prefix();
    let run = Run::new(
        prefix.clone(),
        std::env::temp_dir().join("tandem").join(&prefix),
    );
    let result = supervise(&args, &exe, &config, &overrides, &mission, &run, &run_dir);
    // Whatever happened, nothing of the run stays in /dev/shm or the iceoryx2 root.
    if let Err(e) = run.remove_files() {
        eprintln!("[supervisor] cleaning up the run's files: {e}");
    }
    result
}

fn supervise(
    args: &Args,
    exe: &Path,
    config: &Path,
    overrides: &[String],
    mission: &Mission,
    run: &Run,
    run_dir: &Path,
) -> Result<ExitCode> {
    let stop = stop_flag()?;
    let mut injections = args
        .inject
        .iter()
        .map(|i| parse_injection(i))
        .collect::<Result<Vec<_>>>()?;
    let processes = mission.processes();
    // Where a third-party client finds the run (see docs/ABI.md and examples/).
    let run_info = json!({ "prefix": run.prefix, "root": run.root, "mission": mission.name, "config": config });
    std::fs::write(
        run_dir.join("run.json"),
        serde_json::to_string_pretty(&run_info)?,
    )?;
    eprintln!(
        "[supervisor] run {} (iceoryx2 prefix `{}`, root {})",
        run_dir.display(),
        run.prefix,
        run.root.display()
    );
    let bus = Bus::join(run, "supervisor")?;
    let services = bus.create_all(&processes.woken())?;
    let states = bus.inbox(&PLANT_STATE)?;
    let phases = bus.inbox(&PHASE)?;
    let statuses = bus.inbox(&STATUS)?;
    let events = bus.inbox(&EVENTS)?;
    let timings = bus.inbox(&TIMING)?;

    let common: Vec<String> = {
        let mut v = vec![
            "--config".into(),
            config.display().to_string(),
            "--run".into(),
            run.prefix.clone(),
            "--run-root".into(),
            run.root.display().to_string(),
            "--mode".into(),
            match args.mode {
                Mode::Lockstep => "lockstep".into(),
                Mode::Realtime => "realtime".into(),
            },
        ];
        for o in overrides {
            v.push("--set".into());
            v.push(o.clone());
        }
        v
    };
    // Start order: the logger records from the first message; the plant starts the clock.
    let mut plan: Vec<(String, Vec<String>)> = Vec::new();
    if !args.no_record {
        plan.push((
            "logger".into(),
            vec![
                "logger".into(),
                "--out".into(),
                run_dir.join("run.mcap").display().to_string(),
            ],
        ));
    }
    if processes.coordinator {
        plan.push(("coordinator".into(), vec!["coordinator".into()]));
    }
    for c in mission.controllers() {
        plan.push((
            format!("controller.{}", c.name),
            vec!["controller".into(), "--robot".into(), c.name.clone()],
        ));
    }
    let mut plant = vec!["plant".to_string()];
    if args.mode == Mode::Lockstep && !args.no_record {
        plant.push("--paced-by-logger".into());
    }
    plan.push(("plant".into(), plant));

    let bar = status_bar();
    let mut latest = Latest {
        statuses: vec![None; mission.controllers().len()],
        ..Latest::default()
    };
    let mut children: Vec<Child> = Vec::new();
    let started = Instant::now();
    for (name, sub) in &plan {
        let mut argv = sub.clone();
        argv.extend(common.iter().cloned());
        let child = Child::spawn(name, exe, &argv, bar.clone(), run_dir)?;
        children.push(child);
        // Ready: the child's own event, or it died trying.
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            let mut ready = false;
            events.drain(|e| {
                if e.kind == EventKind::Ready as u32 && e.process_name() == name {
                    ready = true;
                }
            })?;
            if ready {
                break;
            }
            let c = children.last_mut().expect("just pushed");
            if let Some(code) = c.exited() {
                let words = c.last_line();
                stop_all(&mut children, &bar);
                bail!("{name} exited ({code}) before it was ready; its last words: {words}");
            }
            if Instant::now() > deadline || stopping(&stop) {
                stop_all(&mut children, &bar);
                bail!(
                    "{name} did not report ready within 20 s; its last words: {}",
                    children.last().unwrap().last_line()
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    // Watch the run.
    let mut last_line = Instant::now();
    let mut peak_rss: Vec<u64> = vec![0; children.len()];
    let mut failure: Option<String> = None;
    // Restarts per child: when they happened, and when the next one is due.
    let mut history: Vec<Vec<Instant>> = vec![Vec::new(); children.len()];
    let mut due: Vec<Option<Instant>> = vec![None; children.len()];
    let window = Duration::from_secs_f64(args.restart_window_s);
    loop {
        let ready = drain(&states, &phases, &statuses, &events, &timings, &mut latest)?;
        if latest.finished || stopping(&stop) {
            break;
        }
        track_injections(&mut injections, &mut children, &latest, &ready);
        for (i, c) in children.iter_mut().enumerate() {
            peak_rss[i] = peak_rss[i].max(c.peak_rss_kib());
            if due[i].is_none() {
                if let Some(code) = c.exited() {
                    // The plant cannot rejoin yet (no checkpoint): its death ends the run.
                    if c.name() == "plant" {
                        failure = Some(format!(
                            "plant exited ({code}); its last words: {}",
                            c.last_line()
                        ));
                        break;
                    }
                    history[i].retain(|t| t.elapsed() < window);
                    if history[i].len() >= args.max_restarts {
                        failure = Some(format!(
                            "gave up on {} after {} restarts in {:.0} s; it exited ({code}); its last words: {}",
                            c.name(),
                            history[i].len(),
                            args.restart_window_s,
                            c.last_line()
                        ));
                        break;
                    }
                    // Exponential backoff, capped.
                    let backoff =
                        Duration::from_millis((20u64 << history[i].len().min(7)).min(2000));
                    bar.suspend(|| {
                        eprintln!(
                            "[supervisor] {} exited ({code}); restarting in {backoff:?}",
                            c.name()
                        )
                    });
                    // Its iceoryx2 resources go before the new one joins.
                    bus.cleanup_dead_nodes();
                    due[i] = Some(Instant::now() + backoff);
                }
            } else if due[i].is_some_and(|t| Instant::now() >= t) {
                due[i] = None;
                history[i].push(Instant::now());
                c.restart()?;
            }
        }
        if failure.is_some() {
            break;
        }
        if last_line.elapsed() > Duration::from_millis(250) {
            bar.set_message(status_text(mission, &latest, started));
            bar.tick();
            last_line = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let wall = started.elapsed();
    // Orderly stop: the plant first (robots held, final state and timing published), the
    // logger last (it records everything up to the end).
    for (i, c) in children.iter_mut().enumerate() {
        peak_rss[i] = peak_rss[i].max(c.peak_rss_kib());
    }
    let order: Vec<usize> = {
        let mut v: Vec<usize> = (0..children.len()).rev().collect();
        if let Some(pos) = v.iter().position(|&i| children[i].name() == "logger") {
            let l = v.remove(pos);
            v.push(l);
        }
        v
    };
    for i in order {
        children[i].stop(Duration::from_secs(5));
        if children[i].name() == "plant" {
            // The plant's last state and timing.
            std::thread::sleep(Duration::from_millis(20));
            drain(&states, &phases, &statuses, &events, &timings, &mut latest)?;
        }
    }
    drain(&states, &phases, &statuses, &events, &timings, &mut latest)?;
    bar.finish_and_clear();
    drop(services);

    let (Some(state), Some(phase)) = (latest.state, latest.phase) else {
        bail!(
            "the run ended before the plant published its state{}",
            failure.map(|f| format!(": {f}")).unwrap_or_default()
        );
    };
    let statuses: Vec<ControllerStatus> = latest.statuses.iter().flatten().copied().collect();
    let summary = Summary::from_messages(mission, &state, &phase, &statuses);
    let mut out = serde_json::to_value(&summary)?;
    out["mode"] = json!(match args.mode {
        Mode::Lockstep => "lockstep",
        Mode::Realtime => "realtime",
    });
    out["processes"] = json!(children
        .iter()
        .zip(&peak_rss)
        .map(|(c, rss)| json!({
            "name": c.name(),
            "pid": c.pid(),
            "exit": c.exit_text(),
            "restarts": c.restarts(),
            "peak_rss_kib": rss,
        }))
        .collect::<Vec<_>>());
    // The loop's own duration, from the plant's stamps of its first and last state.
    let loop_s = latest.first_state_ns.map_or(wall.as_secs_f64(), |t0| {
        (state.header.stamp_ns.saturating_sub(t0)) as f64 / 1e9
    });
    let mut timing = json!({
        "wall_s": wall.as_secs_f64(),
        "loop_s": loop_s,
        "ticks_per_s": state.header.tick as f64 / loop_s.max(1e-9),
        "fault_events": latest.faults,
    });
    if let (Mode::Realtime, Some(t)) = (args.mode, latest.timing) {
        timing["lateness_us"] =
            json!({ "p50": t.lateness_us[0], "p99": t.lateness_us[1], "max": t.lateness_us[2] });
        timing["deadline_misses"] = json!(t.deadline_misses);
        timing["deadline_miss_ratio"] = json!(t.deadline_misses as f64 / t.ticks.max(1) as f64);
        timing["longest_miss_run"] = json!(t.longest_miss_run);
        timing["latency_us"] = json!(mission
            .robots
            .iter()
            .enumerate()
            .map(|(i, r)| json!({
                "robot": r.name,
                "p50": t.latency_us[i][0],
                "p99": t.latency_us[i][1],
                "max": t.latency_us[i][2],
                "late_commands": t.late_commands[i],
            }))
            .collect::<Vec<_>>());
    }
    out["timing"] = timing;
    out["run"] = run_info;
    out["faults"] = json!(injections
        .iter()
        .map(|i| json!({
            "kind": i.kind,
            "target": i.target,
            "spec": i.spec,
            "at_s": i.at_s,
            "ticks_until_held": i.ticks_until_held,
            "restart_ms": i.restart_ms,
            "max_grasp_stress_m": i.max_stress_m,
            "mission_completed": summary.completed,
        }))
        .collect::<Vec<_>>());
    let path = run_dir.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&out)?)
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "[supervisor] {}: {} at t = {:.2} s ({} ticks, {:.0} ticks/s); summary in {}",
        summary.mission,
        if summary.completed {
            "completed"
        } else if stopping(&stop) {
            "stopped"
        } else {
            "NOT completed"
        },
        summary.sim_time_s,
        summary.ticks,
        state.header.tick as f64 / loop_s.max(1e-9),
        path.display()
    );
    if let Some(f) = failure {
        bail!(f);
    }
    Ok(if summary.completed || stopping(&stop) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Drains every inbox into `latest`; returns the processes that reported ready.
fn drain(
    states: &tandem_messages::bus::Inbox<PlantState>,
    phases: &tandem_messages::bus::Inbox<MissionPhase>,
    statuses: &tandem_messages::bus::Inbox<ControllerStatus>,
    events: &tandem_messages::bus::Inbox<tandem_messages::ProcessEvent>,
    timings: &tandem_messages::bus::Inbox<PlantTiming>,
    latest: &mut Latest,
) -> Result<Vec<String>> {
    let mut ready = Vec::new();
    latest.new_states.clear();
    states.drain(|s| {
        latest.new_states.push(*s);
        if s.header.tick == 0 && latest.first_state_ns.is_none() {
            latest.first_state_ns = Some(s.header.stamp_ns);
        }
        if latest.state.is_none_or(|o| s.header.tick >= o.header.tick) {
            latest.state = Some(*s);
        }
    })?;
    phases.drain(|p| {
        if latest.phase.is_none_or(|o| p.header.tick >= o.header.tick) {
            latest.phase = Some(*p);
        }
    })?;
    statuses.drain(|s| {
        if let Some(slot) = latest.statuses.get_mut(s.controller as usize) {
            if slot.is_none_or(|o| s.header.tick >= o.header.tick) {
                *slot = Some(*s);
            }
        }
    })?;
    events.drain(|e| {
        if e.kind == EventKind::Fault as u32 {
            latest.faults += 1;
        }
        if e.kind == EventKind::Shutdown as u32 && e.process_name() == "plant" {
            latest.finished = true;
        }
        if e.kind == EventKind::Ready as u32 {
            ready.push(e.process_name().to_string());
        }
    })?;
    timings.drain(|t| latest.timing = Some(*t))?;
    Ok(ready)
}

/// Fires due injections and follows their effect: ticks until every robot was held, time
/// until the process was back, the largest grasp stress meanwhile.
fn track_injections(
    injections: &mut [Injection],
    children: &mut [Child],
    latest: &Latest,
    ready: &[String],
) {
    let Some(state) = latest.state else { return };
    for inj in injections.iter_mut() {
        match inj.done_at {
            None if state.time_s >= inj.at_s => {
                if let Some(c) = children.iter_mut().find(|c| c.name() == inj.target) {
                    c.kill();
                    // The tick counts from the plant's side: the first state stamped after
                    // the kill (the supervisor polls, its newest state may be old).
                    inj.done_at = Some((Instant::now(), tandem_messages::bus::now_ns()));
                    inj.kill_tick = None;
                }
            }
            Some((at, kill_ns)) => {
                if inj.restart_ms.is_none() && ready.iter().any(|r| r == &inj.target) {
                    inj.restart_ms = Some(at.elapsed().as_secs_f64() * 1e3);
                }
                for s in &latest.new_states {
                    if s.header.stamp_ns < kill_ns {
                        continue;
                    }
                    let kill_tick = *inj.kill_tick.get_or_insert(s.header.tick.saturating_sub(1));
                    let n = s.robot_count as usize;
                    if inj.ticks_until_held.is_none() && s.robots[..n].iter().all(|r| r.held != 0) {
                        inj.ticks_until_held = Some(s.header.tick.saturating_sub(kill_tick));
                    }
                }
                // During the outage and a second of recovery.
                if inj.restart_ms.is_none()
                    || at.elapsed()
                        < Duration::from_secs_f64(inj.restart_ms.unwrap_or(0.0) / 1e3 + 1.0)
                {
                    inj.max_stress_m = inj.max_stress_m.max(state.object.stress_position_m);
                }
            }
            None => {}
        }
        // A crash loop: kill the target again as soon as it is back.
        if inj.kind == "crashloop" && inj.done_at.is_some() {
            if let Some(c) = children.iter_mut().find(|c| c.name() == inj.target) {
                if ready.iter().any(|r| r == &inj.target) {
                    c.kill();
                }
            }
        }
    }
}

fn status_bar() -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg}").expect("valid template"),
    );
    bar
}

fn status_text(mission: &Mission, latest: &Latest, started: Instant) -> String {
    let Some(s) = latest.state else {
        return "waiting for the plant".into();
    };
    let action = latest
        .phase
        .map_or("-", |p| mission.actions[p.action as usize].name.as_str());
    let rate = s.header.tick as f64 / started.elapsed().as_secs_f64().max(1e-9);
    let lag_us = (tandem_messages::bus::now_ns().saturating_sub(s.header.stamp_ns)) as f64 / 1e3;
    format!(
        "t = {:7.2} s  action {:<14}  {:7.0} ticks/s  state age {:6.0} us  stress {:.3} mm",
        s.time_s,
        action,
        rate,
        lag_us,
        s.object.stress_position_m * 1e3
    )
}

fn stop_all(children: &mut [Child], bar: &indicatif::ProgressBar) {
    for c in children.iter_mut().rev() {
        c.stop(Duration::from_secs(3));
    }
    bar.finish_and_clear();
}
