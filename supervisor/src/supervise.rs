//! The wiring of a launch: starts the children the policy asks for, feeds it what the run
//! shows (ready, heard, exits, the clock), carries out its actions, injects the faults, and
//! at the stop gathers what the summary is made of.

use std::collections::{BTreeMap, VecDeque};
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use tandem_bus::{now_ns, Bus, Outbox, Run, Services, Wake, EVENTS, RESTORE};
use tandem_messages::{EventKind, PlantState, ProcessEvent, Role};
use tandem_missions::{ConfigError, Mission};
use tandem_runfiles::{BridgeReport, ProcessReport, RunInfo};
use tandem_runtime::rt::{stop_flag, stopping};
use tandem_runtime::{RunArgs, Topology};

use crate::argv::{self, logger_paces_plant, restart_words, Argv};
use crate::child::Child;
use crate::inject::{Fault, Injections, Seen, Signal};
use crate::plant_host::PlantHostWatch;
use crate::policy::{self, Action, Observed, Policy, StartFailure};
use crate::status::{status_bar, status_text};
use crate::summary::{GaveUp, OtherHost, RunEnd};
use crate::usage::Usage;
use crate::watch::{Inboxes, Latest};
use crate::{Args, OnHost};

/// A child that did not come up: the launch stops every child and fails with it.
#[derive(Debug, thiserror::Error)]
enum NotStarted {
    /// It exited before it reported ready.
    #[error("{role} exited ({exit}) before it was ready; its last words: {words}")]
    Exited {
        role: Role,
        exit: String,
        words: String,
    },
    /// It did not report ready in time.
    #[error(
        "{role} did not report ready within {} s; its last words: {words}",
        policy::READY_TIMEOUT.as_secs()
    )]
    NotReady { role: Role, words: String },
}

impl NotStarted {
    /// Why the child of `failure` did not start, with how it exited and its last words.
    fn of(failure: StartFailure, exit: String, words: String) -> Self {
        match failure {
            StartFailure::Exited(role) => Self::Exited { role, exit, words },
            StartFailure::NotReady(role) => Self::NotReady { role, words },
        }
    }
}

/// Everything of a run the supervisor holds while it runs.
struct Supervisor<'a> {
    args: &'a Args,
    mission: &'a Mission,
    /// Deployed across hosts: this host.
    on_host: Option<&'a OnHost>,
    exe: &'a Path,
    run_dir: &'a Path,
    /// The children's command lines.
    argv: Argv,
    bus: Bus,
    inboxes: Inboxes,
    /// Exits, restarts and give-ups, for the recording and `tandem top`.
    events_out: Outbox<ProcessEvent>,
    /// A dead plant's last state, for its restart (see `tandem plant --resume`).
    restore: Outbox<PlantState>,
    /// In start order.
    children: Vec<Child>,
    usage: BTreeMap<Role, Usage>,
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
    failure: Option<GaveUp>,
    /// On a host without the plant: the plant's host, watched.
    plant_host: Option<PlantHostWatch>,
    /// That host is gone: this host's part of the run ends.
    plant_gone: bool,
}

/// The mission of a launch, its faults to inject and, deployed across hosts, this host.
#[derive(Clone, Copy)]
pub struct What<'a> {
    /// The mission.
    pub mission: &'a Mission,
    /// Deployed across hosts: this host.
    pub on_host: Option<&'a OnHost>,
    /// `--inject`, checked by [`faults_of`].
    pub faults: &'a [Fault],
    /// The run's own namespace (`--bus`), if it has one.
    pub namespace: Option<tandem_bus::Namespace>,
}

/// The processes of `mission` this host runs.
fn topology_of(mission: &Mission, on_host: Option<&OnHost>) -> Topology {
    let topology = Topology::of(mission);
    match on_host {
        Some(h) => {
            let local = h.deploy.host(&h.name).map(|x| x.processes.clone());
            topology.on_host(local.unwrap_or_default())
        }
        None => topology,
    }
}

/// The faults of `--inject`, each checked against the processes this host runs and the
/// mission's time, before anything of the run is made.
pub fn faults_of(
    args: &Args,
    mission: &Mission,
    on_host: Option<&OnHost>,
) -> Result<Vec<Fault>, ConfigError> {
    let topology = topology_of(mission, on_host);
    let policy = Policy::new(&topology, !args.no_record, mission.faults);
    let processes: Vec<Role> = policy.roles().cloned().collect();
    let faults = args.inject.iter();
    let parse = |i: &String| Fault::parse(i, &processes, mission.max_time_s);
    Ok(faults.map(parse).collect::<Result<Vec<_>, _>>()?)
}

/// Runs the launch of `what` in `run`: writes `run.json`, creates the run's services, watches
/// the children until the stop, then writes the summary; returns the exit code.
pub fn supervise(
    args: &Args,
    exe: &Path,
    config: &Path,
    overrides: &[String],
    what: What<'_>,
    run: &Run,
    run_dir: &Path,
) -> Result<ExitCode> {
    let What {
        mission,
        on_host,
        faults,
        namespace,
    } = what;
    let stop = stop_flag()?;
    let topology = topology_of(mission, on_host);
    let run_info = RunInfo {
        prefix: run.prefix.clone(),
        root: run.root.clone(),
        mission: mission.name.clone(),
        config: config.to_path_buf(),
        overrides: overrides.to_vec(),
        namespace,
    };
    tandem_runfiles::write(&run_dir.join(RunInfo::FILE), &run_info)?;
    eprintln!(
        "[supervisor] run {} (iceoryx2 prefix `{}`, root {}, {})",
        run_dir.display(),
        run.prefix,
        run.root.display(),
        match namespace {
            Some(_) => "its own /dev/shm: observers join with `tandem join`",
            None => "in the host's /dev/shm",
        }
    );
    let bus = Bus::join(run, &Role::Supervisor)?;
    let services = bus.create_all(&topology.woken())?;
    let policy = Policy::new(&topology, !args.no_record, mission.faults);
    let mut s = Supervisor {
        args,
        mission,
        on_host,
        exe,
        run_dir,
        argv: Argv {
            run_dir: run_dir.to_path_buf(),
            deploy: on_host.map(|h| (h.path.clone(), h.name.clone())),
            paced_plant: logger_paces_plant(args.mode, !args.no_record),
            // The arguments every child gets.
            common: RunArgs {
                config: config.to_path_buf(),
                overrides: overrides.to_vec(),
                run: run.prefix.clone(),
                run_root: run.root.clone(),
                mode: args.mode,
            },
        },
        inboxes: Inboxes::open(&bus, &topology)?,
        events_out: bus.outbox(&EVENTS, &[])?,
        restore: bus.outbox(&RESTORE, &[Role::Plant])?,
        wake: bus.wake()?,
        bus,
        children: Vec::new(),
        usage: BTreeMap::new(),
        latest: Latest {
            statuses: vec![None; mission.controllers().len()],
            ..Latest::default()
        },
        policy,
        injections: Injections::new(faults.to_vec(), &topology),
        bar: status_bar(),
        stop,
        started: Instant::now(),
        wall: None,
        failure: None,
        plant_host: on_host.filter(|h| !h.runs_plant()).map(|_| {
            PlantHostWatch::new(Duration::from_secs_f64(mission.faults.plant_host_timeout_s))
        }),
        plant_gone: false,
    };
    // An observer beside the run, not one of its processes: the policy does not watch
    // it; it ends with the run, and is stopped (dropped) after the summary at the latest.
    let _view = match &args.view {
        Some(bind) => Some(Child::spawn(
            &Role::observer("view"),
            exe,
            &argv::view(run_dir, bind),
            s.bar.clone(),
            run_dir,
        )?),
        None => None,
    };
    s.watch()?;
    s.finish(services, run_info)
}

impl Supervisor<'_> {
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
            if self.latest.finished || stopping(&self.stop) || self.plant_host_gone(now) {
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

    /// On a host without the plant: whether the plant's host is gone (said once).
    fn plant_host_gone(&mut self, now: u64) -> bool {
        let heard = self.latest.heard.get(&Role::Plant).copied();
        let Some(silent) = self.plant_host.and_then(|w| w.gone(now, heard)) else {
            return self.plant_gone;
        };
        if !self.plant_gone {
            let host = self
                .on_host
                .map_or("", |h| h.deploy.plant_host().name.as_str());
            self.bar.suspend(|| {
                eprintln!(
                    "[supervisor] no state of the plant for {:.1} s (faults.plant_host_timeout_s): \
                     host {host} is gone; ending this host's part of the run",
                    silent.as_secs_f64()
                )
            });
        }
        self.plant_gone = true;
        true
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
            // After the reaping, if it exited: its whole life's use, read as a zombie.
            let exited = c.exited().is_some();
            let sample = c.usage();
            if let Some((pid, life)) = sample {
                self.usage
                    .entry(role.clone())
                    .or_default()
                    .sample(pid, life);
            }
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
                let argv = self.argv.of(&role);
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
                self.failure = Some(GaveUp {
                    exit: c.exit_text(),
                    last_words: c.last_line(),
                    child,
                    restarts,
                    window_s: window,
                });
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
                let c = find(&mut self.children, &child)?;
                c.restart(&restart_words(resume))?;
                let text = format!("restart {} (pid {})", c.restarts(), c.pid());
                tell(&mut self.events_out, EventKind::Restarted, c, tick, &text)?;
            }
            Action::Stop(role) => return self.stop_child(role),
            Action::Abort(failure) => {
                let (exit, words) = self
                    .child(failure.role())
                    .map(|c| (c.exit_text(), c.last_line()))
                    .unwrap_or_default();
                stop_all(&mut self.children, &self.bar);
                return Err(NotStarted::of(failure, exit, words).into());
            }
        }
        Ok(Vec::new())
    }

    /// Stops one child of the orderly stop (the plant's last state and timing are read
    /// after it); the policy learns it exited.
    fn stop_child(&mut self, role: Role) -> Result<Vec<Action>> {
        self.wall.get_or_insert_with(|| self.started.elapsed());
        if let Some(c) = self.child(&role) {
            c.stop(Duration::from_secs(5));
            let sample = c.usage();
            if let Some((pid, life)) = sample {
                self.usage
                    .entry(role.clone())
                    .or_default()
                    .sample(pid, life);
            }
        }
        if role == Role::Plant {
            std::thread::sleep(Duration::from_millis(20));
            self.inboxes.drain(&mut self.latest, now_ns())?;
        }
        Ok(self.policy.step(now_ns(), Observed::Exited(role)))
    }

    /// After the stop: the summary, and the exit code.
    fn finish(mut self, services: Services, run: RunInfo) -> Result<ExitCode> {
        self.inboxes.drain(&mut self.latest, now_ns())?;
        self.bar.finish_and_clear();
        drop(services);
        let ending = RunEnd {
            mission: self.mission,
            mode: self.args.mode,
            other_host: self.on_host.filter(|h| !h.runs_plant()).map(|h| OtherHost {
                name: &h.name,
                plant_host: &h.deploy.plant_host().name,
            }),
            latest: &self.latest,
            injections: &self.injections,
            processes: self.process_reports(),
            run,
            bridge: self.bridge_report(),
            wall: self.wall.unwrap_or_else(|| self.started.elapsed()),
            stopped: stopping(&self.stop),
            failure: self.failure.clone(),
            run_dir: self.run_dir,
        }
        .end()?;
        ending.report.write(&ending.path)?;
        eprintln!("{}", ending.line);
        Ok(ExitCode::from(ending.exit.code()?))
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
                peak_rss_kib: self.usage.get(c.role()).map_or(0, Usage::peak_rss_kib),
                cpu_s: self.usage.get(c.role()).map_or(0.0, Usage::cpu_s),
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

/// Stops every child, the last started first (a failed start).
fn stop_all(children: &mut [Child], bar: &indicatif::ProgressBar) {
    for c in children.iter_mut().rev() {
        c.stop(Duration::from_secs(3));
    }
    bar.finish_and_clear();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_child_that_did_not_start_says_how() {
        let words = || "bind: address in use".to_string();
        let exited = NotStarted::of(
            StartFailure::Exited(Role::Plant),
            "exit status: 2".into(),
            words(),
        );
        assert_eq!(
            exited.to_string(),
            "plant exited (exit status: 2) before it was ready; its last words: bind: address in use"
        );
        let late = NotStarted::of(
            StartFailure::NotReady(Role::Coordinator),
            "running".into(),
            words(),
        );
        assert_eq!(
            late.to_string(),
            format!(
                "coordinator did not report ready within {} s; its last words: bind: address in use",
                policy::READY_TIMEOUT.as_secs()
            )
        );
    }
}
