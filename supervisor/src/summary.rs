//! The end of a launch, pure: from what the run observed by its stop ([`RunEnd`]) to the
//! file it leaves (`summary.json`, or `host.json` on a host without the plant), the line
//! it reports and its exit code ([`Ending`]). The wiring gathers, writes and prints.

use std::path::{Path, PathBuf};
use std::time::Duration;

use tandem_messages::{ControllerStatus, Role};
use tandem_missions::{Mission, Summary};
use tandem_runfiles::{
    BridgeReport, FileError, HostSummary, LaunchSummary, ProcessReport, RealtimeTiming, RunInfo,
    Timing,
};
use tandem_runtime::Mode;

use crate::inject::Injections;
use crate::watch::Latest;

/// A child restarted too often: the run fails with it (after its summary is written).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "gave up on {child} after {restarts} restarts in {window_s:.0} s; it exited ({exit}); \
     its last words: {last_words}"
)]
pub struct GaveUp {
    /// The child.
    pub child: Role,
    /// Its restarts within the window.
    pub restarts: usize,
    /// The restart window (s).
    pub window_s: f64,
    /// How it last exited.
    pub exit: String,
    /// Its last line of output.
    pub last_words: String,
}

/// The plant's host ended without a state of the plant: there is no summary to write.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "the run ended before the plant published its state{}",
    failure.as_ref().map(|f| format!(": {f}")).unwrap_or_default()
)]
pub struct NoState {
    /// Why the run failed, if it did.
    pub failure: Option<GaveUp>,
}

/// A host of a deployment that does not run the plant.
#[derive(Clone, Copy, Debug)]
pub struct OtherHost<'a> {
    /// Its name.
    pub name: &'a str,
    /// The name of the host that runs the plant (and writes the run's summary).
    pub plant_host: &'a str,
}

/// What a run observed by its stop: all its summary is made of.
pub struct RunEnd<'a> {
    /// The mission.
    pub mission: &'a Mission,
    /// The timing mode.
    pub mode: Mode,
    /// Deployed across hosts on a host without the plant: this host (else the run's
    /// summary is written).
    pub other_host: Option<OtherHost<'a>>,
    /// The newest messages of the run.
    pub latest: &'a Latest,
    /// The injected faults.
    pub injections: &'a Injections,
    /// Every child, in start order.
    pub processes: Vec<ProcessReport>,
    /// The run (as in `run.json`).
    pub run: RunInfo,
    /// What this host's bridge reported (deployed across hosts).
    pub bridge: Option<BridgeReport>,
    /// Wall time from the first start to the stop.
    pub wall: Duration,
    /// A stop was asked for (SIGINT, SIGTERM).
    pub stopped: bool,
    /// Why the run failed (a child given up on).
    pub failure: Option<GaveUp>,
    /// The run directory, where the file goes.
    pub run_dir: &'a Path,
}

/// The file a launch leaves in its run directory.
#[derive(Clone, Debug, PartialEq)]
pub enum Report {
    /// `summary.json`: the run's (one host, or the plant's host of a deployment).
    Run(Box<LaunchSummary>),
    /// `host.json`: a host without the plant.
    Host(Box<HostSummary>),
}

impl Report {
    /// Writes it to `path`.
    pub fn write(&self, path: &Path) -> Result<(), FileError> {
        match self {
            Self::Run(s) => tandem_runfiles::write(path, s),
            Self::Host(s) => tandem_runfiles::write(path, s),
        }
    }
}

/// How a launch exits.
#[derive(Clone, Debug, PartialEq)]
pub enum Exit {
    /// Code 0: the mission completed (or, on a host without the plant, the plant finished
    /// the run), or a stop was asked for.
    Success,
    /// Code 1: it did not.
    NotCompleted,
    /// The launch fails with this error (code 1 too, after the message).
    Failed(GaveUp),
}

impl Exit {
    /// The exit code, or the error the launch fails with.
    pub fn code(self) -> Result<u8, GaveUp> {
        match self {
            Self::Success => Ok(0),
            Self::NotCompleted => Ok(1),
            Self::Failed(f) => Err(f),
        }
    }
}

/// The end of a launch.
#[derive(Clone, Debug, PartialEq)]
pub struct Ending {
    /// The file to write.
    pub report: Report,
    /// Where.
    pub path: PathBuf,
    /// The line that says how it went and where the file is.
    pub line: String,
    /// How the launch exits.
    pub exit: Exit,
}

impl RunEnd<'_> {
    /// The summary and the exit code of what the run observed.
    pub fn end(self) -> Result<Ending, NoState> {
        match self.other_host {
            Some(host) => Ok(self.host(host)),
            None => self.run(),
        }
    }

    /// How a run exits: completed or stopped, or not; a failure overrides both.
    fn exit(&self, completed: bool) -> Exit {
        match &self.failure {
            Some(f) => Exit::Failed(f.clone()),
            None if completed || self.stopped => Exit::Success,
            None => Exit::NotCompleted,
        }
    }

    /// `summary.json`: the mission's summary from the plant's last messages, the timing,
    /// the processes and the faults.
    fn run(self) -> Result<Ending, NoState> {
        let latest = self.latest;
        let (Some(state), Some(phase)) = (latest.state, latest.phase) else {
            return Err(NoState {
                failure: self.failure,
            });
        };
        let statuses: Vec<ControllerStatus> = latest.statuses.iter().flatten().copied().collect();
        let summary = Summary::from_messages(self.mission, &state, &phase, &statuses);
        // The loop's own duration, from the plant's stamps of its first and last state.
        let loop_s = latest.first_state_ns.map_or(self.wall.as_secs_f64(), |t0| {
            (state.header.stamp_ns.saturating_sub(t0)) as f64 / 1e9
        });
        let ticks_per_s = state.header.tick as f64 / loop_s.max(1e-9);
        let realtime = match (self.mode, latest.timing) {
            (Mode::Realtime, Some(t)) => Some(RealtimeTiming::of(&t, self.mission)),
            _ => None,
        };
        let path = self.run_dir.join(LaunchSummary::FILE);
        let line = format!(
            "[supervisor] {}: {} at t = {:.2} s ({} ticks, {ticks_per_s:.0} ticks/s); summary in {}",
            summary.mission,
            if summary.completed {
                "completed"
            } else if self.stopped {
                "stopped"
            } else {
                "NOT completed"
            },
            summary.sim_time_s,
            summary.ticks,
            path.display()
        );
        let exit = self.exit(summary.completed);
        let out = LaunchSummary {
            mode: self.mode,
            processes: self.processes,
            timing: Timing {
                wall_s: self.wall.as_secs_f64(),
                loop_s,
                ticks_per_s,
                fault_events: latest.faults,
                realtime,
            },
            run: self.run,
            faults: self.injections.reports(summary.completed),
            bridge: self.bridge,
            summary,
        };
        Ok(Ending {
            report: Report::Run(Box::new(out)),
            path,
            line,
            exit,
        })
    }

    /// `host.json` of a host without the plant: its own processes and faults.
    fn host(self, host: OtherHost<'_>) -> Ending {
        let completed = self.latest.finished;
        let path = self.run_dir.join(HostSummary::FILE);
        let line = format!(
            "[supervisor] host {}: {}; its summary in {} (the run's is on host {})",
            host.name,
            if completed {
                "the plant finished the run"
            } else if self.stopped {
                "stopped"
            } else {
                "the run did NOT finish"
            },
            path.display(),
            host.plant_host
        );
        let exit = self.exit(completed);
        let out = HostSummary {
            host: host.name.to_string(),
            mode: self.mode,
            plant_finished: completed,
            wall_s: self.wall.as_secs_f64(),
            processes: self.processes,
            faults: self.injections.reports(completed),
            run: self.run,
            bridge: self.bridge,
        };
        Ending {
            report: Report::Host(Box::new(out)),
            path,
            line,
            exit,
        }
    }
}

#[cfg(test)]
mod tests {
    use tandem_messages::{MissionPhase, PlantState, PlantTiming};
    use tandem_runtime::Topology;
    use tandem_testkit::mission;

    use super::*;
    use crate::inject::Fault;

    /// One kill of the left controller.
    fn injections(m: &Mission) -> Injections {
        let topology = Topology::of(m);
        let fault = Fault::parse(
            "kill:controller.left@1.0",
            &topology.start_order(true),
            12.0,
        );
        Injections::new(vec![fault.unwrap()], &topology)
    }

    /// The plant's last messages: 1500 ticks in 2 s of its stamps, completed or not.
    fn latest(completed: bool) -> Latest {
        let mut state = PlantState::default();
        state.header.tick = 1500;
        state.header.stamp_ns = 3_000_000_000;
        state.time_s = 1.5;
        let phase = MissionPhase {
            completed: u8::from(completed),
            ..MissionPhase::default()
        };
        Latest {
            state: Some(state),
            phase: Some(phase),
            first_state_ns: Some(1_000_000_000),
            finished: true,
            faults: 3,
            ..Latest::default()
        }
    }

    fn gave_up() -> GaveUp {
        GaveUp {
            child: Role::Coordinator,
            restarts: 3,
            window_s: 10.0,
            exit: "signal: 9 (SIGKILL)".into(),
            last_words: "bye".into(),
        }
    }

    fn run_end<'a>(m: &'a Mission, latest: &'a Latest, inj: &'a Injections) -> RunEnd<'a> {
        RunEnd {
            mission: m,
            mode: Mode::Lockstep,
            other_host: None,
            latest,
            injections: inj,
            processes: vec![ProcessReport {
                name: Role::Plant,
                pid: 7,
                exit: "exit status: 0".into(),
                restarts: 0,
                peak_rss_kib: 1024,
                cpu_s: 0.5,
            }],
            run: RunInfo {
                prefix: "tdm1x0_".into(),
                root: "/tmp/tandem/tdm1x0_".into(),
                mission: m.name.clone(),
                config: "/c.toml".into(),
                overrides: Vec::new(),
                namespace: None,
            },
            bridge: None,
            wall: Duration::from_millis(2500),
            stopped: false,
            failure: None,
            run_dir: Path::new("/r"),
        }
    }

    fn run_summary(e: &Ending) -> &LaunchSummary {
        match &e.report {
            Report::Run(s) => s,
            Report::Host(_) => panic!("a host summary"),
        }
    }

    fn host_summary(e: &Ending) -> &HostSummary {
        match &e.report {
            Report::Host(s) => s,
            Report::Run(_) => panic!("a run summary"),
        }
    }

    #[test]
    fn a_completed_run_writes_its_summary_and_exits_0() {
        let (m, latest) = (mission("cooperative"), latest(true));
        let inj = injections(&m);
        let e = run_end(&m, &latest, &inj).end().unwrap();
        assert_eq!(e.exit, Exit::Success);
        assert_eq!(e.exit.clone().code(), Ok(0));
        assert_eq!(e.path, Path::new("/r/summary.json"));
        assert_eq!(
            e.line,
            format!(
                "[supervisor] {}: completed at t = 1.50 s (1500 ticks, 750 ticks/s); \
                 summary in /r/summary.json",
                m.name
            )
        );
        let s = run_summary(&e);
        assert!(s.summary.completed);
        assert_eq!((s.summary.ticks, s.mode), (1500, Mode::Lockstep));
        // The loop's duration is the plant's stamps', not the wall time.
        assert_eq!((s.timing.loop_s, s.timing.ticks_per_s), (2.0, 750.0));
        assert_eq!((s.timing.wall_s, s.timing.fault_events), (2.5, 3));
        assert!(s.timing.realtime.is_none());
        assert_eq!(s.processes[0].pid, 7);
        assert_eq!(s.run.prefix, "tdm1x0_");
        assert!(s.faults[0].mission_completed);
        assert!(s.bridge.is_none());
    }

    #[test]
    fn a_run_not_completed_exits_1() {
        let (m, latest) = (mission("cooperative"), latest(false));
        let inj = injections(&m);
        let e = run_end(&m, &latest, &inj).end().unwrap();
        assert_eq!(e.exit, Exit::NotCompleted);
        assert_eq!(e.exit.clone().code(), Ok(1));
        assert!(
            e.line.contains(": NOT completed at t = 1.50 s"),
            "{}",
            e.line
        );
        let s = run_summary(&e);
        assert!(!s.summary.completed);
        assert!(!s.faults[0].mission_completed);
    }

    #[test]
    fn a_stop_asked_for_exits_0_completed_or_not() {
        let m = mission("cooperative");
        let inj = injections(&m);
        for completed in [false, true] {
            let latest = latest(completed);
            let mut end = run_end(&m, &latest, &inj);
            end.stopped = true;
            let e = end.end().unwrap();
            assert_eq!(e.exit, Exit::Success);
            let said = if completed { "completed" } else { "stopped" };
            assert!(e.line.contains(&format!(": {said} at t")), "{}", e.line);
        }
    }

    #[test]
    fn a_child_given_up_on_fails_the_launch_after_its_summary() {
        let (m, latest) = (mission("cooperative"), latest(true));
        let inj = injections(&m);
        let mut end = run_end(&m, &latest, &inj);
        end.failure = Some(gave_up());
        end.stopped = true;
        let e = end.end().unwrap();
        assert_eq!(e.exit, Exit::Failed(gave_up()));
        assert!(
            run_summary(&e).summary.completed,
            "the summary is still written"
        );
        let error = e.exit.code().unwrap_err();
        assert_eq!(
            error.to_string(),
            "gave up on coordinator after 3 restarts in 10 s; it exited (signal: 9 (SIGKILL)); \
             its last words: bye"
        );
    }

    #[test]
    fn without_a_state_of_the_plant_there_is_no_summary() {
        let (m, latest) = (mission("cooperative"), Latest::default());
        let inj = injections(&m);
        let error = run_end(&m, &latest, &inj).end().unwrap_err();
        assert_eq!(
            error.to_string(),
            "the run ended before the plant published its state"
        );
        let mut end = run_end(&m, &latest, &inj);
        end.failure = Some(gave_up());
        let error = end.end().unwrap_err();
        assert_eq!(
            error.to_string(),
            format!(
                "the run ended before the plant published its state: {}",
                gave_up()
            )
        );
    }

    #[test]
    fn real_time_adds_the_plants_timing_when_it_came() {
        let m = mission("cooperative");
        let inj = injections(&m);
        let mut latest = latest(true);
        for (mode, timing, has) in [
            (Mode::Realtime, true, true),
            (Mode::Realtime, false, false),
            (Mode::Lockstep, true, false),
        ] {
            latest.timing = timing.then(PlantTiming::default);
            let mut end = run_end(&m, &latest, &inj);
            end.mode = mode;
            let e = end.end().unwrap();
            let s = run_summary(&e);
            assert_eq!(s.mode, mode);
            assert_eq!(
                s.timing.realtime.is_some(),
                has,
                "{mode:?}, timing {timing}"
            );
        }
    }

    #[test]
    fn without_the_plants_first_stamp_the_loop_takes_the_wall_time() {
        let m = mission("cooperative");
        let inj = injections(&m);
        let mut latest = latest(true);
        latest.first_state_ns = None;
        let e = run_end(&m, &latest, &inj).end().unwrap();
        let t = &run_summary(&e).timing;
        assert_eq!((t.loop_s, t.ticks_per_s), (2.5, 600.0));
    }

    #[test]
    fn a_host_without_the_plant_writes_its_own_summary_and_exits_as_the_plant_ended() {
        let m = mission("cooperative");
        let inj = injections(&m);
        let host = OtherHost {
            name: "arm",
            plant_host: "base",
        };
        // Needs no state of the plant: only whether its end reached this host.
        for (finished, stopped, exit, said) in [
            (true, false, Exit::Success, "the plant finished the run"),
            (false, false, Exit::NotCompleted, "the run did NOT finish"),
            (false, true, Exit::Success, "stopped"),
        ] {
            let latest = Latest {
                finished,
                ..Latest::default()
            };
            let mut end = run_end(&m, &latest, &inj);
            end.other_host = Some(host);
            end.stopped = stopped;
            let e = end.end().unwrap();
            assert_eq!(e.exit, exit);
            assert_eq!(e.path, Path::new("/r/host.json"));
            assert_eq!(
                e.line,
                format!(
                    "[supervisor] host arm: {said}; its summary in /r/host.json \
                     (the run's is on host base)"
                )
            );
            let s = host_summary(&e);
            assert_eq!((s.host.as_str(), s.plant_finished), ("arm", finished));
            assert_eq!((s.wall_s, s.mode), (2.5, Mode::Lockstep));
            assert_eq!(s.faults[0].mission_completed, finished);
            assert_eq!(s.processes.len(), 1);
        }
        let latest = Latest::default();
        let mut end = run_end(&m, &latest, &inj);
        end.other_host = Some(host);
        end.failure = Some(gave_up());
        assert_eq!(end.end().unwrap().exit, Exit::Failed(gave_up()));
    }
}
