//! `tandem launch`: the supervisor of a run.
//!
//! It creates every iceoryx2 service of the run before any child starts (and holds them),
//! starts the logger, the coordinator, the controllers and the plant in that order, each
//! after the previous one reported ready, forwards their output, shows a status line, and
//! when the plant reports the run finished (or on SIGINT/SIGTERM) stops them in order,
//! writes `summary.json` and removes every file of the run from `/dev/shm` and the
//! iceoryx2 root.

mod child;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use serde_json::json;
use tandem_bus::{
    remove_stale_runs, Bus, Inbox, Run, EVENTS, LOGGER_PROGRESS, PHASE, PLANT_STATE, RESTORE,
    STATUS, TIMING,
};
use tandem_messages::Role;
use tandem_messages::{
    ControllerStatus, EventKind, LoggerProgress, MissionPhase, PlantState, PlantTiming,
    ProcessEvent,
};
use tandem_missions::{FaultLimits, Mission, Summary};
use tandem_runtime::rt::{stop_flag, stopping};
use tandem_runtime::{Mode, Topology};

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
    /// Fault injection (repeatable): `kill:PROCESS@T` sends SIGKILL to PROCESS (e.g.
    /// `controller.left`, `plant`) when the simulated time reaches T seconds;
    /// `stop:PROCESS@T+D` sends SIGSTOP at T, then SIGCONT after D seconds of wall time;
    /// `crashloop:PROCESS@T` kills it again at every restart from then on. The restart
    /// policy and the watchdogs are the config's `[faults]` values.
    #[arg(long, value_name = "kill:PROCESS@T")]
    pub inject: Vec<String>,
}

/// One `--inject` fault and what came of it.
struct Injection {
    kind: String,
    target: String,
    at_s: f64,
    /// `stop`: wall time between SIGSTOP and SIGCONT.
    stop_for: Option<Duration>,
    /// When it fired: wall clock and monotonic stamp.
    done_at: Option<(Instant, u64)>,
    continued: bool,
    /// The plant's tick at the fault.
    fault_tick: Option<u64>,
    /// The plant's tick when the stack first noticed (a fault event, or the exit).
    detected_tick: Option<u64>,
    /// The newest tick the plant reached during the outage.
    outage_tick: Option<u64>,
    /// The robots the fault concerns (set when it fires): its own robots, every arm while
    /// the object is held; none for the logger.
    affected: Vec<usize>,
    restart_ms: Option<f64>,
    ticks_until_held: Option<u64>,
    max_stress_m: f64,
}

fn parse_injection(spec: &str, processes: &[String]) -> Result<Injection> {
    let bad = || {
        anyhow::anyhow!(
            "--inject {spec}: expected KIND:PROCESS@SECONDS (kill, crashloop) or \
             stop:PROCESS@SECONDS+SECONDS, e.g. kill:controller.left@4.0 or stop:coordinator@5.0+0.3"
        )
    };
    let (kind, rest) = spec.split_once(':').ok_or_else(bad)?;
    let (target, at) = rest.split_once('@').ok_or_else(bad)?;
    let (at, stop_for) = match (kind, at.split_once('+')) {
        ("stop", Some((at, d))) => {
            let d: f64 = d.parse().map_err(|_| bad())?;
            if !(d.is_finite() && d >= 0.0) {
                return Err(bad());
            }
            (at, Some(Duration::from_secs_f64(d)))
        }
        ("kill" | "crashloop", None) => (at, None),
        _ => return Err(bad()),
    };
    if !processes.iter().any(|p| p == target) {
        bail!(
            "--inject {spec}: no process `{target}` in this run (processes: {})",
            processes.join(", ")
        );
    }
    let at_s: f64 = at.parse().map_err(|_| bad())?;
    Ok(Injection {
        kind: kind.into(),
        target: target.into(),
        at_s,
        stop_for,
        done_at: None,
        continued: false,
        fault_tick: None,
        detected_tick: None,
        outage_tick: None,
        affected: Vec::new(),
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
    /// Fault events of the last drain: (stamp, tick).
    new_faults: Vec<(u64, u64)>,
    /// Stamp of the first plant state seen (the loop's start).
    first_state_ns: Option<u64>,
    /// Per process: when it was last heard from (any message, or its heartbeat).
    heard: BTreeMap<String, Instant>,
}

impl Latest {
    fn hear(&mut self, process: &str) {
        match self.heard.get_mut(process) {
            Some(at) => *at = Instant::now(),
            None => {
                self.heard.insert(process.to_string(), Instant::now());
            }
        }
    }
}

/// The run's inboxes and who publishes what.
struct Inboxes {
    states: Inbox<PlantState>,
    phases: Inbox<MissionPhase>,
    statuses: Inbox<ControllerStatus>,
    events: Inbox<ProcessEvent>,
    timings: Inbox<PlantTiming>,
    progress: Inbox<LoggerProgress>,
    /// Process names of the controllers, by index, and of the phase owner.
    controllers: Vec<String>,
    phase_owner: String,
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
    let topology = Topology::of(mission);
    // Where a third-party client finds the run (see docs/ABI.md and examples/).
    let run_info = json!({ "prefix": run.prefix, "root": run.root, "mission": mission.name, "config": config, "overrides": overrides });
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
    let bus = Bus::join(run, &Role::Supervisor)?;
    let services = bus.create_all(&topology.woken())?;
    let controller_names: Vec<String> = mission
        .controllers()
        .iter()
        .map(|c| format!("controller.{}", c.name))
        .collect();
    let inboxes = Inboxes {
        states: bus.inbox(&PLANT_STATE)?,
        phases: bus.inbox(&PHASE)?,
        statuses: bus.inbox(&STATUS)?,
        events: bus.inbox(&EVENTS)?,
        timings: bus.inbox(&TIMING)?,
        progress: bus.inbox(&LOGGER_PROGRESS)?,
        phase_owner: topology.phase_owner().to_string(),
        controllers: controller_names,
    };
    // Exits, restarts and give-ups, for the recording and `tandem top`.
    let mut events_out = bus.outbox(&EVENTS, &[])?;
    // A dead plant's last state, for its restart (see `tandem plant --resume`).
    let mut restore = bus.outbox(&RESTORE, &[Role::Plant])?;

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
    if topology.has_coordinator() {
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
    let names: Vec<String> = plan.iter().map(|(n, _)| n.clone()).collect();
    let robots_of: BTreeMap<String, Vec<usize>> = mission
        .controllers()
        .into_iter()
        .map(|c| (format!("controller.{}", c.name), c.robots))
        .collect();
    let mut injections = args
        .inject
        .iter()
        .map(|i| parse_injection(i, &names))
        .collect::<Result<Vec<_>>>()?;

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
            inboxes.events.drain(|e| {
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
    let limits = mission.faults;
    let mut last_line = Instant::now();
    let mut peak_rss: Vec<u64> = vec![0; children.len()];
    let mut failure: Option<String> = None;
    // Restarts per child: when they happened, and when the next one is due.
    let mut history: Vec<Vec<Instant>> = vec![Vec::new(); children.len()];
    let mut due: Vec<Option<Instant>> = vec![None; children.len()];
    let window = Duration::from_secs_f64(limits.restart_window_s);
    loop {
        let ready = inboxes.drain(&mut latest)?;
        if latest.finished || stopping(&stop) {
            break;
        }
        track_injections(&mut injections, &mut children, &latest, &ready, &robots_of);
        for (i, c) in children.iter_mut().enumerate() {
            peak_rss[i] = peak_rss[i].max(c.peak_rss_kib());
            if due[i].is_none() {
                if c.exited().is_none() {
                    if let Some(why) = hung(c.name(), &latest, &limits) {
                        bar.suspend(|| {
                            eprintln!("[supervisor] {} hangs ({why}): killing it", c.name())
                        });
                        c.kill();
                        latest.heard.remove(c.name());
                    }
                }
                if let Some(code) = c.exited() {
                    let tick = latest.state.map_or(0, |s| s.header.tick);
                    for inj in injections.iter_mut().filter(|j| j.target == c.name()) {
                        // Only a fault still in its outage: an earlier one is over.
                        if inj.done_at.is_some()
                            && inj.restart_ms.is_none()
                            && inj.detected_tick.is_none()
                        {
                            inj.detected_tick = Some(tick);
                        }
                    }
                    let text = format!("exited ({code})");
                    tell(&mut events_out, EventKind::Exited, c, tick, &text)?;
                    history[i].retain(|t| t.elapsed() < window);
                    if history[i].len() as u64 >= limits.max_restarts {
                        let text = "restarted too often: given up";
                        tell(&mut events_out, EventKind::GaveUp, c, tick, text)?;
                        failure = Some(format!(
                            "gave up on {} after {} restarts in {:.0} s; it exited ({code}); its last words: {}",
                            c.name(),
                            history[i].len(),
                            limits.restart_window_s,
                            c.last_line()
                        ));
                        break;
                    }
                    // Exponential backoff, capped.
                    let backoff = Duration::from_secs_f64(
                        (limits.backoff_initial_s * 2f64.powi(history[i].len() as i32))
                            .min(limits.backoff_max_s),
                    );
                    bar.suspend(|| {
                        eprintln!(
                            "[supervisor] {} exited ({code}); restarting in {backoff:?}",
                            c.name()
                        )
                    });
                    if c.name() == "plant" {
                        // Its checkpoint: the newest state it published, all of which is
                        // still readable before its resources go.
                        latest.new_states.clear();
                        inboxes.drain(&mut latest)?;
                        if let Some(s) = latest.state {
                            restore.send(s)?;
                        }
                    }
                    // Its iceoryx2 resources go before the new one joins.
                    bus.cleanup_dead_nodes();
                    due[i] = Some(Instant::now() + backoff);
                }
            } else if due[i].is_some_and(|t| Instant::now() >= t) {
                due[i] = None;
                history[i].push(Instant::now());
                // Judged again once it is heard from.
                latest.heard.remove(c.name());
                let resume = c.name() == "plant" && latest.state.is_some();
                c.restart(&if resume {
                    vec!["--resume".into()]
                } else {
                    vec![]
                })?;
                let tick = latest.state.map_or(0, |s| s.header.tick);
                let text = format!("restart {} (pid {})", c.restarts(), c.pid());
                tell(&mut events_out, EventKind::Restarted, c, tick, &text)?;
            }
        }
        if failure.is_some() {
            break;
        }
        // A restarting plant picks its checkpoint up as history.
        restore.refresh()?;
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
            inboxes.drain(&mut latest)?;
        }
    }
    inboxes.drain(&mut latest)?;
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
            "at_s": i.at_s,
            "ticks_until_detected": i.detected_tick.zip(i.fault_tick).map(|(d, f)| d.saturating_sub(f)),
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

impl Inboxes {
    /// Drains every inbox into `latest`; returns the processes that reported ready.
    fn drain(&self, latest: &mut Latest) -> Result<Vec<String>> {
        let mut ready = Vec::new();
        latest.new_states.clear();
        latest.new_faults.clear();
        self.states.drain(|s| {
            latest.new_states.push(*s);
            if s.header.tick == 0 && latest.first_state_ns.is_none() {
                latest.first_state_ns = Some(s.header.stamp_ns);
            }
            if latest.state.is_none_or(|o| s.header.tick >= o.header.tick) {
                latest.state = Some(*s);
            }
        })?;
        if !latest.new_states.is_empty() {
            latest.hear("plant");
        }
        if self.phases.drain(|p| {
            if latest.phase.is_none_or(|o| p.header.tick >= o.header.tick) {
                latest.phase = Some(*p);
            }
        })? > 0
        {
            latest.hear(&self.phase_owner);
        }
        let mut heard = [false; tandem_messages::MAX_ROBOTS];
        self.statuses.drain(|s| {
            if let Some(slot) = latest.statuses.get_mut(s.controller as usize) {
                if slot.is_none_or(|o| s.header.tick >= o.header.tick) {
                    let mut s = *s;
                    if let Some(old) = slot {
                        carry_final_errors(old, &mut s);
                    }
                    *slot = Some(s);
                }
                heard[s.controller as usize] = true;
            }
        })?;
        for (name, _) in self.controllers.iter().zip(heard).filter(|(_, h)| *h) {
            latest.hear(name);
        }
        if self.progress.latest()?.is_some() {
            latest.hear("logger");
        }
        let mut senders: Vec<String> = Vec::new();
        self.events.drain(|e| {
            let who = e.process_name();
            if !senders.iter().any(|s| s == who) {
                senders.push(who.to_string());
            }
            if e.kind == EventKind::Fault as u32 {
                latest.faults += 1;
                latest.new_faults.push((e.header.stamp_ns, e.header.tick));
            }
            if e.kind == EventKind::Shutdown as u32 && e.process_name() == "plant" {
                latest.finished = true;
            }
            if e.kind == EventKind::Ready as u32 {
                ready.push(e.process_name().to_string());
            }
        })?;
        for s in &senders {
            latest.hear(s);
        }
        self.timings.drain(|t| latest.timing = Some(*t))?;
        Ok(ready)
    }
}

/// Publishes a supervisor event about child `c` (its exit code, or its new pid).
fn tell(
    out: &mut tandem_bus::Outbox<ProcessEvent>,
    kind: EventKind,
    c: &Child,
    tick: u64,
    text: &str,
) -> Result<()> {
    // From the supervisor (not the child: that would count as a sign of its life).
    let mut e = ProcessEvent::new(kind, "supervisor", &format!("{}: {text}", c.name()));
    e.code = c.exit_code();
    e.pid = c.pid();
    e.header.tick = tick;
    out.send(e)?;
    Ok(())
}

/// A restarted controller has not seen the tasks that were active before it started:
/// their final errors come from its predecessor's statuses.
fn carry_final_errors(old: &ControllerStatus, new: &mut ControllerStatus) {
    let n = (new.task_count as usize).min(old.task_count as usize);
    for (o, t) in old.tasks[..n].iter().zip(new.tasks[..n].iter_mut()) {
        if o.task == t.task && o.was_active != 0 && t.was_active == 0 {
            t.was_active = 1;
            t.last_active_error = o.last_active_error;
            t.last_active_angle_error = o.last_active_angle_error;
        }
    }
}

/// Whether `process` hangs: it has published nothing, not even its heartbeat, for
/// `hang_timeout_s`.
fn hung(process: &str, latest: &Latest, limits: &FaultLimits) -> Option<String> {
    let at = *latest.heard.get(process)?;
    let silent = at.elapsed();
    (silent > Duration::from_secs_f64(limits.hang_timeout_s))
        .then(|| format!("silent for {:.0} ms", silent.as_secs_f64() * 1e3))
}

/// Fires due injections and follows their effect: ticks until the stack noticed and until
/// every robot was held, time until the process was back, the largest grasp stress meanwhile.
fn track_injections(
    injections: &mut [Injection],
    children: &mut [Child],
    latest: &Latest,
    ready: &[String],
    robots_of: &BTreeMap<String, Vec<usize>>,
) {
    let Some(state) = latest.state else { return };
    let at_rest = |r: &tandem_messages::RobotState| {
        r.qdot.iter().chain(&r.vehicle_velocity).all(|v| *v == 0.0)
    };
    for inj in injections.iter_mut() {
        let child = children.iter_mut().find(|c| c.name() == inj.target);
        match (inj.done_at, child) {
            (None, Some(c)) if state.time_s >= inj.at_s => {
                if inj.kind == "stop" {
                    c.signal(libc::SIGSTOP);
                } else {
                    c.kill();
                }
                // The tick counts from the plant's side: the first state stamped after
                // the fault (the supervisor polls, its newest state may be old).
                inj.done_at = Some((Instant::now(), tandem_bus::now_ns()));
                let all: Vec<usize> = (0..state.robot_count as usize).collect();
                let held_object = state.object.attached != 0;
                inj.affected = match inj.target.as_str() {
                    "logger" => Vec::new(),
                    "plant" => all,
                    "coordinator" if held_object => all,
                    "coordinator" => Vec::new(),
                    _ if held_object => all,
                    name => robots_of.get(name).cloned().unwrap_or_default(),
                };
            }
            (Some((at, fault_ns)), child) => {
                if let (Some(c), Some(d)) = (child, inj.stop_for) {
                    if !inj.continued && at.elapsed() >= d {
                        c.signal(libc::SIGCONT);
                        inj.continued = true;
                    }
                }
                // Noticed: a fault event during the outage (a later one belongs to
                // something else).
                if inj.detected_tick.is_none() && inj.restart_ms.is_none() {
                    if let Some((_, t)) = latest.new_faults.iter().find(|(ns, _)| *ns >= fault_ns) {
                        inj.detected_tick = Some(*t);
                    }
                }
                // Back: restarted (after a kill, or a hang kill), or heard from after SIGCONT.
                let back = ready.iter().any(|r| r == &inj.target)
                    || (inj.continued
                        && latest
                            .heard
                            .get(&inj.target)
                            .is_some_and(|h| *h > at + inj.stop_for.unwrap_or_default()));
                if inj.restart_ms.is_none() && back {
                    inj.restart_ms = Some(at.elapsed().as_secs_f64() * 1e3);
                    // Lockstep: the plant waited for the process, so the world stood still
                    // (at most the tick in progress was finished).
                    if inj.ticks_until_held.is_none() && !inj.affected.is_empty() {
                        inj.ticks_until_held = match (inj.fault_tick, inj.outage_tick) {
                            (_, None) => Some(0), // not a single state meanwhile
                            (Some(f), Some(m)) if m <= f + 1 => Some(m - f),
                            _ => None,
                        };
                    }
                }
                for s in &latest.new_states {
                    if s.header.stamp_ns < fault_ns {
                        continue;
                    }
                    // The plant's own fault: its first state after it is the one it
                    // resumes from (or continues with).
                    let own = inj.target == "plant";
                    let tick = *inj.fault_tick.get_or_insert(if own {
                        s.header.tick
                    } else {
                        s.header.tick.saturating_sub(1)
                    });
                    if inj.restart_ms.is_none() {
                        inj.outage_tick = Some(inj.outage_tick.unwrap_or(0).max(s.header.tick));
                    }
                    // Every affected robot at zero velocity, during the outage.
                    if inj.ticks_until_held.is_none()
                        && inj.restart_ms.is_none()
                        && !inj.affected.is_empty()
                        && (own || inj.affected.iter().all(|&r| at_rest(&s.robots[r])))
                    {
                        inj.ticks_until_held = Some(s.header.tick.saturating_sub(tick));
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
            _ => {}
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
    let lag_us = (tandem_bus::now_ns().saturating_sub(s.header.stamp_ns)) as f64 / 1e3;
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
