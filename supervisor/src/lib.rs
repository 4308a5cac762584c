//! `tandem launch`: the supervisor of a run.
//!
//! It creates every iceoryx2 service of the run before any child starts (and holds them),
//! starts the logger, the coordinator, the controllers and the plant in that order, each
//! after the previous one reported ready, forwards their output, shows a status line, and
//! when the plant reports the run finished (or on SIGINT/SIGTERM) stops them in order,
//! writes `summary.json` and removes every file of the run from `/dev/shm` and the
//! iceoryx2 root. If the supervisor itself dies, the kernel signals every child and they
//! stop in order (see `child`); the next launch removes what the dead run left.

mod child;
pub mod inject;
pub mod policy;
mod watch;

use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use tandem_bus::{now_ns, remove_stale_runs, Bus, Outbox, Run, Services, Wake, EVENTS, RESTORE};
use tandem_messages::{ControllerStatus, EventKind, PlantState, ProcessEvent, Role};
use tandem_missions::{Deploy, Mission, Summary};
use tandem_runfiles::{
    BridgeReport, HostSummary, LaunchSummary, ProcessReport, RealtimeTiming, RunInfo, Timing,
};
use tandem_runtime::rt::{stop_flag, stopping};
use tandem_runtime::{Mode, RunArgs, Topology};

use child::Child;
use inject::{Fault, Injections, Seen, Signal};
use policy::{Action, Observed, Policy, StartFailure};
use watch::{Inboxes, Latest};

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
    /// Run across hosts (docs/DEPLOY.md): the deployment file says which host runs which
    /// processes and each host's Zenoh endpoints. Run `launch` on every host, with --host.
    #[arg(long, value_name = "FILE", requires = "host")]
    pub deploy: Option<PathBuf>,
    /// This host's name in the deployment: its supervisor starts its processes and its
    /// bridge (the `bridge` process of --inject).
    #[arg(long, value_name = "NAME", requires = "deploy")]
    pub host: Option<String>,
}

/// This host of a deployment across hosts.
struct OnHost {
    /// The deployment file (absolute: the bridge gets it).
    path: PathBuf,
    deploy: Deploy,
    /// This host's name.
    name: String,
}

impl OnHost {
    /// The deployment of `args`, checked against the run's processes (the logger counts
    /// as one even with --no-record: the file is the run's, not the launch's).
    fn of(args: &Args, mission: &Mission) -> Result<Option<Self>> {
        let (Some(path), Some(name)) = (&args.deploy, &args.host) else {
            return Ok(None);
        };
        let path = std::fs::canonicalize(path).with_context(|| format!("{}", path.display()))?;
        let deploy = Deploy::load(&path)?;
        deploy.check(&Topology::of(mission).start_order(true))?;
        if deploy.host(name).is_none() {
            let names: Vec<&str> = deploy.hosts.iter().map(|h| h.name.as_str()).collect();
            bail!(
                "{}: no host `{name}` (its hosts: {})",
                path.display(),
                names.join(", ")
            );
        }
        Ok(Some(Self {
            path,
            deploy,
            name: name.clone(),
        }))
    }

    /// Whether this host runs the plant (it writes the run's summary).
    fn runs_plant(&self) -> bool {
        self.deploy.plant_host().name == self.name
    }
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

/// Everything of a run the supervisor holds while it runs.
struct Supervisor<'a> {
    args: &'a Args,
    mission: &'a Mission,
    /// Deployed across hosts: this host.
    on_host: Option<&'a OnHost>,
    exe: &'a Path,
    run_dir: &'a Path,
    /// Arguments every child gets.
    common: Vec<String>,
    bus: Bus,
    inboxes: Inboxes,
    /// Exits, restarts and give-ups, for the recording and `tandem top`.
    events_out: Outbox<ProcessEvent>,
    /// A dead plant's last state, for its restart (see `tandem plant --resume`).
    restore: Outbox<PlantState>,
    /// In start order.
    children: Vec<Child>,
    peak_rss: BTreeMap<Role, u64>,
    latest: Latest,
    policy: Policy,
    injections: Injections,
    /// The supervisor's wake-up: every process's events wake it.
    wake: Wake,
    bar: indicatif::ProgressBar,
    stop: Arc<AtomicBool>,
    started: Instant,
    /// Wall time from the first start to the stop.
    wall: Option<Duration>,
    /// Why the run failed (a child given up on).
    failure: Option<String>,
}

/// The mission of a launch and, deployed across hosts, this host.
#[derive(Clone, Copy)]
struct What<'a> {
    mission: &'a Mission,
    on_host: Option<&'a OnHost>,
}

fn supervise(
    args: &Args,
    exe: &Path,
    config: &Path,
    overrides: &[String],
    what: What<'_>,
    run: &Run,
    run_dir: &Path,
) -> Result<ExitCode> {
    let What { mission, on_host } = what;
    let stop = stop_flag()?;
    let mut topology = Topology::of(mission);
    if let Some(h) = on_host {
        let local = h.deploy.host(&h.name).map(|x| x.processes.clone());
        topology = topology.on_host(local.unwrap_or_default());
    }
    let run_info = RunInfo {
        prefix: run.prefix.clone(),
        root: run.root.clone(),
        mission: mission.name.clone(),
        config: config.to_path_buf(),
        overrides: overrides.to_vec(),
    };
    tandem_runfiles::write(&run_dir.join(RunInfo::FILE), &run_info)?;
    eprintln!(
        "[supervisor] run {} (iceoryx2 prefix `{}`, root {})",
        run_dir.display(),
        run.prefix,
        run.root.display()
    );
    let bus = Bus::join(run, &Role::Supervisor)?;
    let services = bus.create_all(&topology.woken())?;
    let policy = Policy::new(&topology, !args.no_record, mission.faults);
    let processes: Vec<Role> = policy.roles().cloned().collect();
    let faults = args
        .inject
        .iter()
        .map(|i| Fault::parse(i, &processes))
        .collect::<Result<Vec<_>, _>>()?;
    let mut s = Supervisor {
        args,
        mission,
        on_host,
        exe,
        run_dir,
        // The arguments every child gets.
        common: RunArgs {
            config: config.to_path_buf(),
            overrides: overrides.to_vec(),
            run: run.prefix.clone(),
            run_root: run.root.clone(),
            mode: args.mode,
        }
        .to_argv(),
        inboxes: Inboxes::open(&bus, &topology)?,
        events_out: bus.outbox(&EVENTS, &[])?,
        restore: bus.outbox(&RESTORE, &[Role::Plant])?,
        wake: bus.wake()?,
        bus,
        children: Vec::new(),
        peak_rss: BTreeMap::new(),
        latest: Latest {
            statuses: vec![None; mission.controllers().len()],
            ..Latest::default()
        },
        policy,
        injections: Injections::new(faults, &topology),
        bar: status_bar(),
        stop,
        started: Instant::now(),
        wall: None,
        failure: None,
    };
    s.watch()?;
    s.finish(services, run_info)
}

impl Supervisor<'_> {
    /// The subcommand and arguments of `role`.
    fn argv(&self, role: &Role) -> Vec<String> {
        let mut v: Vec<String> = match role {
            Role::Logger => vec![
                "logger".into(),
                "--out".into(),
                self.run_dir.join("run.mcap").display().to_string(),
            ],
            Role::Controller(name) => vec!["controller".into(), "--robot".into(), name.clone()],
            Role::Bridge => match self.on_host {
                Some(h) => vec![
                    "bridge".into(),
                    "--deploy".into(),
                    h.path.display().to_string(),
                    "--host".into(),
                    h.name.clone(),
                    "--stats".into(),
                    self.run_dir.join(BridgeReport::FILE).display().to_string(),
                ],
                None => vec!["bridge".into()],
            },
            Role::Plant if self.args.mode == Mode::Lockstep && !self.args.no_record => {
                vec!["plant".into(), "--paced-by-logger".into()]
            }
            other => vec![other.to_string()],
        };
        v.extend(self.common.iter().cloned());
        v
    }

    fn child(&mut self, role: &Role) -> Option<&mut Child> {
        find(&mut self.children, role).ok()
    }

    fn tick(&self) -> u64 {
        self.latest.state.map_or(0, |s| s.header.tick)
    }

    /// Starts the children in order, watches them until the run ends and stops them in
    /// order: the policy decides, this carries it out.
    fn watch(&mut self) -> Result<()> {
        let actions = self.policy.start(now_ns());
        self.execute(actions)?;
        let mut last_line = Instant::now();
        while !self.policy.finished() {
            let now = now_ns();
            self.inboxes.drain(&mut self.latest, now)?;
            // Ready first: a short run's plant may report ready and finished at once.
            let ready = std::mem::take(&mut self.latest.ready);
            for r in &ready {
                let actions = self.policy.step(now, Observed::Ready(r.clone()));
                self.execute(actions)?;
            }
            if self.latest.finished || stopping(&self.stop) {
                let why = if self.latest.finished {
                    Observed::PlantFinished
                } else {
                    Observed::StopRequested
                };
                let actions = self.policy.step(now, why);
                self.execute(actions)?;
                continue;
            }
            self.observe(now, &ready)?;
            if self.failure.is_some() || self.policy.finished() {
                continue;
            }
            // A restarting plant picks its checkpoint up as history.
            self.restore.refresh()?;
            if last_line.elapsed() > Duration::from_millis(250) {
                self.bar
                    .set_message(status_text(self.mission, &self.latest, self.started));
                self.bar.tick();
                last_line = Instant::now();
            }
            self.wait()?;
        }
        Ok(())
    }

    /// Waits until a process's event wakes the supervisor (a ready, a heartbeat, the
    /// plant's end), the policy's next deadline, or at most a short poll: child exits are
    /// reaped with waitpid and fault injection follows the plant's states, neither of which
    /// wakes it.
    fn wait(&mut self) -> Result<()> {
        let poll = Duration::from_millis(if self.policy.started() { 10 } else { 5 });
        let now = now_ns();
        let until = self
            .policy
            .next_deadline()
            .map_or(poll, |t| Duration::from_nanos(t.saturating_sub(now)));
        // Never zero: a zero receive timeout of iceoryx2's socket-based wait blocks for good.
        self.wake
            .wait(poll.min(until).max(Duration::from_millis(1)))?;
        Ok(())
    }

    /// One look at the run: faults to inject, news for the policy (ready, heard, exits,
    /// deadlines), and what it decides.
    fn observe(&mut self, now: u64, ready: &[Role]) -> Result<()> {
        if self.policy.started() {
            let seen = Seen {
                // The time of the injection itself: the loop's `now` is from before the
                // drain, which a loaded machine may make long.
                now_ns: now_ns(),
                state: self.latest.state.as_ref(),
                new_states: &self.latest.new_states,
                new_faults: &self.latest.new_faults,
                ready,
                heard: &self.latest.heard,
            };
            for (target, signal) in self.injections.step(&seen) {
                if let Some(c) = self.child(&target) {
                    match signal {
                        Signal::Kill => c.kill(),
                        Signal::Stop => c.signal(libc::SIGSTOP),
                        Signal::Continue => c.signal(libc::SIGCONT),
                    }
                }
            }
        }
        let mut news: Vec<Observed> = self
            .latest
            .new_heard
            .drain(..)
            .map(Observed::Heard)
            .collect();
        if self.latest.state.is_some() {
            news.push(Observed::Checkpoint);
        }
        news.push(Observed::Time);
        for o in news {
            let actions = self.policy.step(now, o);
            self.execute(actions)?;
        }
        for role in self.policy.alive() {
            let Some(c) = self.child(&role) else { continue };
            if role == Role::Plant && c.exited_unreaped() {
                // Its end may have come between the drain and now: read it while the
                // plant is a zombie (the run's admission still knows it as the run's); a
                // finished plant is not restarted (the loop stops the run next).
                self.inboxes.drain(&mut self.latest, now)?;
                if self.latest.finished {
                    break;
                }
            }
            let Some(c) = self.child(&role) else { continue };
            let rss = c.peak_rss_kib();
            let exited = c.exited().is_some();
            let peak = self.peak_rss.entry(role.clone()).or_default();
            *peak = (*peak).max(rss);
            if exited {
                let tick = self.tick();
                self.injections.exited(&role, tick);
                let actions = self.policy.step(now, Observed::Exited(role));
                self.execute(actions)?;
                if self.policy.finished() || self.failure.is_some() {
                    break;
                }
            }
        }
        Ok(())
    }

    /// Carries out `actions` and whatever they lead to.
    fn execute(&mut self, actions: Vec<Action>) -> Result<()> {
        let mut queue = VecDeque::from(actions);
        while let Some(a) = queue.pop_front() {
            queue.extend(self.act(a)?);
        }
        Ok(())
    }

    /// Carries out one action; the policy's answer to its outcome.
    fn act(&mut self, action: Action) -> Result<Vec<Action>> {
        let tick = self.tick();
        match action {
            Action::Spawn(role) => {
                let argv = self.argv(&role);
                let c = Child::spawn(&role, self.exe, &argv, self.bar.clone(), self.run_dir)?;
                self.children.push(c);
            }
            Action::Kill { child, silent } => {
                let ms = silent.as_secs_f64() * 1e3;
                self.bar.suspend(|| {
                    eprintln!("[supervisor] {child} hangs (silent for {ms:.0} ms): killing it")
                });
                if let Some(c) = self.child(&child) {
                    c.kill();
                }
            }
            Action::PublishExited(role) => {
                let c = find(&mut self.children, &role)?;
                let text = format!("exited ({})", c.exit_text());
                tell(&mut self.events_out, EventKind::Exited, c, tick, &text)?;
            }
            Action::GiveUp { child, restarts } => {
                let window = self.mission.faults.restart_window_s;
                let c = find(&mut self.children, &child)?;
                let text = "restarted too often: given up";
                tell(&mut self.events_out, EventKind::GaveUp, c, tick, text)?;
                self.failure = Some(format!(
                    "gave up on {child} after {restarts} restarts in {window:.0} s; it exited ({}); its last words: {}",
                    c.exit_text(),
                    c.last_line()
                ));
            }
            Action::BackOff { child, delay } => {
                let code = self
                    .child(&child)
                    .map(|c| c.exit_text())
                    .unwrap_or_default();
                self.bar.suspend(|| {
                    eprintln!("[supervisor] {child} exited ({code}); restarting in {delay:?}")
                });
            }
            Action::RestoreCheckpoint => {
                // Its checkpoint: the newest state it published, all of which is still
                // readable before its resources go.
                self.inboxes.drain(&mut self.latest, now_ns())?;
                if let Some(s) = self.latest.state {
                    self.restore.send(s)?;
                }
            }
            Action::CleanDeadNodes => {
                self.bus.cleanup_dead_nodes();
            }
            Action::Restart { child, resume } => {
                let extra: Vec<String> = if resume {
                    vec!["--resume".into()]
                } else {
                    vec![]
                };
                let c = find(&mut self.children, &child)?;
                c.restart(&extra)?;
                let text = format!("restart {} (pid {})", c.restarts(), c.pid());
                tell(&mut self.events_out, EventKind::Restarted, c, tick, &text)?;
            }
            Action::Stop(role) => return self.stop_child(role),
            Action::Abort(failure) => {
                let (role, why) = match &failure {
                    StartFailure::Exited(r) => (r, "exited"),
                    StartFailure::NotReady(r) => (r, "not ready"),
                };
                let (code, words) = self
                    .child(role)
                    .map(|c| (c.exit_text(), c.last_line()))
                    .unwrap_or_default();
                stop_all(&mut self.children, &self.bar);
                if why == "exited" {
                    bail!("{role} exited ({code}) before it was ready; its last words: {words}");
                }
                bail!(
                    "{role} did not report ready within {} s; its last words: {words}",
                    policy::READY_TIMEOUT.as_secs()
                );
            }
        }
        Ok(Vec::new())
    }

    /// Stops one child of the orderly stop (the plant's last state and timing are read
    /// after it); the policy learns it exited.
    fn stop_child(&mut self, role: Role) -> Result<Vec<Action>> {
        self.wall.get_or_insert_with(|| self.started.elapsed());
        if let Some(c) = self.child(&role) {
            let rss = c.peak_rss_kib();
            c.stop(Duration::from_secs(5));
            let peak = self.peak_rss.entry(role.clone()).or_default();
            *peak = (*peak).max(rss);
        }
        if role == Role::Plant {
            std::thread::sleep(Duration::from_millis(20));
            self.inboxes.drain(&mut self.latest, now_ns())?;
        }
        Ok(self.policy.step(now_ns(), Observed::Exited(role)))
    }

    /// After the stop: the summary, and the exit code.
    fn finish(mut self, services: Services, run_info: RunInfo) -> Result<ExitCode> {
        self.inboxes.drain(&mut self.latest, now_ns())?;
        self.bar.finish_and_clear();
        drop(services);
        let wall = self.wall.unwrap_or_else(|| self.started.elapsed());
        if let Some(h) = self.on_host.filter(|h| !h.runs_plant()) {
            return self.finish_host(h, wall, run_info);
        }
        let (Some(state), Some(phase)) = (self.latest.state, self.latest.phase) else {
            bail!(
                "the run ended before the plant published its state{}",
                self.failure.map(|f| format!(": {f}")).unwrap_or_default()
            );
        };
        let statuses: Vec<ControllerStatus> =
            self.latest.statuses.iter().flatten().copied().collect();
        let summary = Summary::from_messages(self.mission, &state, &phase, &statuses);
        // The loop's own duration, from the plant's stamps of its first and last state.
        let loop_s = self.latest.first_state_ns.map_or(wall.as_secs_f64(), |t0| {
            (state.header.stamp_ns.saturating_sub(t0)) as f64 / 1e9
        });
        let ticks_per_s = state.header.tick as f64 / loop_s.max(1e-9);
        let realtime = match (self.args.mode, self.latest.timing) {
            (Mode::Realtime, Some(t)) => Some(RealtimeTiming::of(&t, self.mission)),
            _ => None,
        };
        let out = LaunchSummary {
            mode: self.args.mode,
            processes: self.process_reports(),
            timing: Timing {
                wall_s: wall.as_secs_f64(),
                loop_s,
                ticks_per_s,
                fault_events: self.latest.faults,
                realtime,
            },
            run: run_info,
            faults: self.injections.reports(summary.completed),
            bridge: self.bridge_report(),
            summary,
        };
        let path = self.run_dir.join(LaunchSummary::FILE);
        tandem_runfiles::write(&path, &out)?;
        let stopped = stopping(&self.stop);
        let s = &out.summary;
        eprintln!(
            "[supervisor] {}: {} at t = {:.2} s ({} ticks, {ticks_per_s:.0} ticks/s); summary in {}",
            s.mission,
            if s.completed {
                "completed"
            } else if stopped {
                "stopped"
            } else {
                "NOT completed"
            },
            s.sim_time_s,
            s.ticks,
            path.display()
        );
        if let Some(f) = self.failure {
            bail!(f);
        }
        Ok(if s.completed || stopped {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        })
    }

    /// The end on a host without the plant: its own processes and faults (`host.json`);
    /// the plant's host writes the run's summary.
    fn finish_host(self, h: &OnHost, wall: Duration, run: RunInfo) -> Result<ExitCode> {
        let completed = self.latest.finished;
        let out = HostSummary {
            host: h.name.clone(),
            mode: self.args.mode,
            plant_finished: completed,
            wall_s: wall.as_secs_f64(),
            processes: self.process_reports(),
            faults: self.injections.reports(completed),
            run,
            bridge: self.bridge_report(),
        };
        let path = self.run_dir.join(HostSummary::FILE);
        tandem_runfiles::write(&path, &out)?;
        let stopped = stopping(&self.stop);
        eprintln!(
            "[supervisor] host {}: {}; its summary in {} (the run's is on host {})",
            h.name,
            if completed {
                "the plant finished the run"
            } else if stopped {
                "stopped"
            } else {
                "the run did NOT finish"
            },
            path.display(),
            h.deploy.plant_host().name
        );
        if let Some(f) = self.failure {
            bail!(f);
        }
        Ok(if completed || stopped {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        })
    }

    /// What this host's bridge wrote when it stopped (deployed across hosts).
    fn bridge_report(&self) -> Option<BridgeReport> {
        self.on_host?;
        let path = self.run_dir.join(BridgeReport::FILE);
        match tandem_runfiles::read(&path, "bridge.json") {
            Ok(r) => Some(r),
            Err(e) => {
                eprintln!("[supervisor] no report of the bridge: {e}");
                None
            }
        }
    }

    fn process_reports(&self) -> Vec<ProcessReport> {
        self.children
            .iter()
            .map(|c| ProcessReport {
                name: c.role().clone(),
                pid: c.pid(),
                exit: c.exit_text(),
                restarts: c.restarts(),
                peak_rss_kib: self.peak_rss.get(c.role()).copied().unwrap_or(0),
            })
            .collect()
    }
}

/// The child of `role`.
fn find<'a>(children: &'a mut [Child], role: &Role) -> Result<&'a mut Child> {
    children
        .iter_mut()
        .find(|c| c.role() == role)
        .with_context(|| format!("no child {role}"))
}

/// Publishes a supervisor event about child `c` (its exit code, or its new pid).
fn tell(
    out: &mut Outbox<ProcessEvent>,
    kind: EventKind,
    c: &Child,
    tick: u64,
    text: &str,
) -> Result<()> {
    // From the supervisor (not the child: that would count as a sign of its life).
    let mut e = ProcessEvent::new(
        kind,
        &Role::Supervisor.to_string(),
        &format!("{}: {text}", c.name()),
    );
    e.code = c.exit_code();
    e.pid = c.pid();
    e.header.tick = tick;
    out.send(e)?;
    Ok(())
}

/// `tandem launch`: runs the mission as processes, then removes the run's files.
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
    // Where every run's iceoryx2 root is made (below).
    let roots = std::env::temp_dir().join("tandem");
    let stale = remove_stale_runs(&roots);
    if stale > 0 {
        eprintln!("[supervisor] removed {stale} files of earlier runs whose supervisor is gone");
    }
    // A short root: iceoryx2 puts unix sockets there, and their paths are limited to 108 bytes.
    let prefix = Run::fresh_prefix();
    let run = Run::new(prefix.clone(), roots.join(&prefix));
    let on_host = OnHost::of(&args, &mission)?;
    let result = supervise(
        &args,
        &exe,
        &config,
        &overrides,
        What {
            mission: &mission,
            on_host: on_host.as_ref(),
        },
        &run,
        &run_dir,
    );
    // Whatever happened, nothing of the run stays in /dev/shm or the iceoryx2 root.
    if let Err(e) = run.remove_files() {
        eprintln!("[supervisor] cleaning up the run's files: {e}");
    }
    result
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
