//! `summary.json`: the mission's summary, the processes, the timing, the faults.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tandem_messages::protocol::{Stage, STAGES};
use tandem_messages::{PlantTiming, Role};
use tandem_missions::{Mission, Summary};
use tandem_runtime::Mode;

use crate::{read, BridgeReport, FaultReport, FileError, RunInfo};

/// How one child ended, for the summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProcessReport {
    /// Its role (`plant`, `controller.left`, ...).
    pub name: Role,
    /// Its last pid.
    pub pid: u32,
    /// How it ended (`exit status: 0`, `signal: 9 (SIGKILL)`), or `running`.
    pub exit: String,
    /// How often it was restarted.
    pub restarts: u32,
    /// Its largest peak resident set size over its lives (KiB).
    pub peak_rss_kib: u64,
    /// Its CPU time (user plus system) over its lives (s): each ended life's whole, read
    /// as it exited, and the running life's as last sampled; 0 in a summary written
    /// before this was measured.
    #[serde(default)]
    pub cpu_s: f64,
}

/// Median, 99th percentile and maximum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl From<[f64; 3]> for Percentiles {
    fn from([p50, p99, max]: [f64; 3]) -> Self {
        Self { p50, p99, max }
    }
}

/// State-to-command latency of one robot (real time).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotLatency {
    /// The robot's name.
    pub robot: String,
    /// Latency (us).
    #[serde(flatten)]
    pub latency: Percentiles,
    /// Commands that arrived after the plant had stepped on.
    pub late_commands: u64,
    /// Steps it was held with the object (no tick with every arm's command, or a hold).
    pub held_ticks: u64,
    /// Its commands' period, stage by stage (docs/PROTOCOL.md, "One period").
    pub stages_us: StageBudget,
}

/// The stages of one real-time period ([`Stage`]), each over the commands applied (us).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageBudget {
    /// The plant's deadline to its wake-up (the scheduler's lateness).
    pub wake: Percentiles,
    /// The plant's wake-up to the state's publish (its step of the world).
    pub step: Percentiles,
    /// The state's publish to the controller's request (or command, alone).
    pub first_pass: Percentiles,
    /// The request to the coordinator having the tick's pair.
    pub request: Percentiles,
    /// The pair to the coordinator's answer.
    pub coordinator: Percentiles,
    /// The answer to the controller's command.
    pub second_pass: Percentiles,
    /// The command to the plant's step that applies it.
    pub command: Percentiles,
}

impl From<&[[f64; 3]; STAGES]> for StageBudget {
    fn from(s: &[[f64; 3]; STAGES]) -> Self {
        let at = |stage: Stage| s[stage as usize].into();
        Self {
            wake: at(Stage::Wake),
            step: at(Stage::Step),
            first_pass: at(Stage::FirstPass),
            request: at(Stage::Request),
            coordinator: at(Stage::Coordinator),
            second_pass: at(Stage::SecondPass),
            command: at(Stage::Command),
        }
    }
}

/// The real-time part of the timing: the plant's own statistics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RealtimeTiming {
    /// Tick lateness behind its absolute deadline (us).
    pub lateness_us: Percentiles,
    /// Ticks that started more than one period late.
    pub deadline_misses: u64,
    /// `deadline_misses` per tick.
    pub deadline_miss_ratio: f64,
    /// Longest run of consecutive misses.
    pub longest_miss_run: u64,
    /// Per robot.
    pub latency_us: Vec<RobotLatency>,
}

impl RealtimeTiming {
    /// From the plant's timing message, with the robots' names of `mission`.
    pub fn of(t: &PlantTiming, mission: &Mission) -> Self {
        Self {
            lateness_us: t.lateness_us.into(),
            deadline_misses: t.deadline_misses,
            deadline_miss_ratio: t.deadline_misses as f64 / t.ticks.max(1) as f64,
            longest_miss_run: t.longest_miss_run,
            latency_us: mission
                .robots
                .iter()
                .enumerate()
                .map(|(i, r)| RobotLatency {
                    robot: r.name.clone(),
                    latency: t.latency_us[i].into(),
                    late_commands: t.late_commands[i],
                    held_ticks: t.held_ticks[i],
                    stages_us: (&t.stages_us[i]).into(),
                })
                .collect(),
        }
    }
}

/// How long the run took.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall time of the watch (from the last start to the stop), s.
    pub wall_s: f64,
    /// The loop's own duration, from the plant's stamps of its first and last state, s.
    pub loop_s: f64,
    /// Ticks over `loop_s`.
    pub ticks_per_s: f64,
    /// Fault events published during the run.
    pub fault_events: u64,
    /// Real time only.
    #[serde(flatten)]
    pub realtime: Option<RealtimeTiming>,
}

/// `summary.json` of a launch: the mission's summary (as `tandem sim` writes it), then the
/// launch's own parts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LaunchSummary {
    /// What `tandem sim --summary-json` writes, at the top level.
    #[serde(flatten)]
    pub summary: Summary,
    /// The timing mode.
    pub mode: Mode,
    /// Every child, in start order.
    pub processes: Vec<ProcessReport>,
    /// How long it took.
    pub timing: Timing,
    /// The run (as in `run.json`).
    pub run: RunInfo,
    /// The injected faults, in `--inject` order.
    pub faults: Vec<FaultReport>,
    /// Deployed across hosts: what this host's bridge measured (the right arm's commands
    /// across it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bridge: Option<BridgeReport>,
}

impl LaunchSummary {
    /// Its file name in a run directory.
    pub const FILE: &'static str = "summary.json";

    /// Reads `summary.json` of the run directory `dir`.
    pub fn read(dir: &Path) -> Result<Self, FileError> {
        read(&dir.join(Self::FILE), "summary.json")
    }

    /// The report of `process`, if it ran.
    pub fn process(&self, process: &Role) -> Option<&ProcessReport> {
        self.processes.iter().find(|p| p.name == *process)
    }

    /// The first injected fault on `target`.
    pub fn fault_on(&self, target: &Role) -> Option<&FaultReport> {
        self.faults.iter().find(|f| f.target == *target)
    }
}

/// The parts of a summary in which a lockstep launch must equal `tandem sim`
/// ([`tandem_missions::summary::DETERMINISTIC_KEYS`]) that differ between `a` and `b`.
pub fn deterministic_differences(a: &Summary, b: &Summary) -> Vec<&'static str> {
    let same = [
        a.ticks == b.ticks,
        a.actions == b.actions,
        a.final_ == b.final_,
        a.grasp_stress == b.grasp_stress,
        a.grasp_force == b.grasp_force,
        a.completed == b.completed,
        a.max_joint_limit_violation_rad.to_bits() == b.max_joint_limit_violation_rad.to_bits(),
    ];
    tandem_missions::summary::DETERMINISTIC_KEYS
        .into_iter()
        .zip(same)
        .filter(|(_, same)| !same)
        .map(|(k, _)| k)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FaultKind, HopReport};
    use tandem_missions::summary::{ActionRecord, Final, GraspStress};

    fn sample(realtime: bool) -> LaunchSummary {
        LaunchSummary {
            summary: Summary {
                mission: "m".into(),
                completed: true,
                sim_time_s: 1.5,
                ticks: 1500,
                actions: vec![ActionRecord {
                    name: "a".into(),
                    start_s: 0.0,
                }],
                final_: Final {
                    robots: Vec::new(),
                    object_position_error_m: Some(1e-4),
                },
                max_joint_limit_violation_rad: 0.0,
                grasp_stress: Some(GraspStress::default()),
                grasp_force: None,
            },
            mode: if realtime {
                Mode::Realtime
            } else {
                Mode::Lockstep
            },
            processes: vec![ProcessReport {
                name: Role::controller("left"),
                pid: 7,
                exit: "exit status: 0".into(),
                restarts: 1,
                peak_rss_kib: 1024,
                cpu_s: 0.5,
            }],
            timing: Timing {
                wall_s: 2.0,
                loop_s: 1.9,
                ticks_per_s: 789.5,
                fault_events: 0,
                realtime: realtime.then(|| RealtimeTiming {
                    lateness_us: [1.0, 2.0, 3.0].into(),
                    deadline_misses: 1,
                    deadline_miss_ratio: 0.001,
                    longest_miss_run: 1,
                    latency_us: vec![RobotLatency {
                        robot: "left".into(),
                        latency: [4.0, 5.0, 6.0].into(),
                        late_commands: 0,
                        held_ticks: 2,
                        stages_us: (&[[1.0, 2.0, 3.0]; STAGES]).into(),
                    }],
                }),
            },
            run: RunInfo {
                prefix: "tdm1x0_".into(),
                root: "/tmp/tandem/tdm1x0_".into(),
                mission: "m".into(),
                config: "/c.toml".into(),
                overrides: vec!["mission.dt=0.001".into()],
                namespace: None,
            },
            faults: vec![FaultReport {
                kind: FaultKind::Kill,
                target: Role::controller("left"),
                at_s: 1.0,
                ticks_until_detected: Some(2),
                ticks_until_held: None,
                restart_ms: Some(12.5),
                max_grasp_stress_m: 0.0,
                max_internal_force_n: None,
                mission_completed: true,
            }],
            bridge: None,
        }
    }

    #[test]
    fn a_summary_across_hosts_carries_its_bridges_report_and_round_trips() {
        let mut s = sample(true);
        s.bridge = Some(BridgeReport {
            host: "base".into(),
            streams: vec![HopReport {
                stream: "command.right".into(),
                samples: 10,
                p50_us: 40.0,
                p99_us: 90.0,
                max_us: 120.5,
            }],
            duplicates_dropped: 2,
            resent: 6,
            misfits_dropped: 1,
            not_theirs_dropped: 0,
        });
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(v["bridge"]["streams"][0]["stream"], "command.right");
        let back: LaunchSummary = serde_json::from_value(v).unwrap();
        assert_eq!(back, s);
        // Without a deployment the key is absent, and files without it still read.
        let plain = serde_json::to_value(sample(true)).unwrap();
        assert!(plain.get("bridge").is_none());
    }

    #[test]
    fn the_summary_keeps_its_documented_keys_in_order_and_round_trips() {
        for realtime in [false, true] {
            let s = sample(realtime);
            let v = serde_json::to_value(&s).unwrap();
            let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
            assert_eq!(
                keys,
                [
                    "mission",
                    "completed",
                    "sim_time_s",
                    "ticks",
                    "actions",
                    "final",
                    "max_joint_limit_violation_rad",
                    "grasp_stress",
                    "mode",
                    "processes",
                    "timing",
                    "run",
                    "faults"
                ]
            );
            assert_eq!(v["mode"], if realtime { "realtime" } else { "lockstep" });
            assert_eq!(v["processes"][0]["name"], "controller.left");
            assert_eq!(v["faults"][0]["kind"], "kill");
            assert!(v["faults"][0]["ticks_until_held"].is_null());
            let timing: Vec<&str> = v["timing"]
                .as_object()
                .unwrap()
                .keys()
                .map(String::as_str)
                .collect();
            if realtime {
                assert_eq!(timing.len(), 9);
                let robot = v["timing"]["latency_us"][0].as_object().unwrap();
                let robot: Vec<&str> = robot.keys().map(String::as_str).collect();
                assert_eq!(
                    robot,
                    [
                        "robot",
                        "p50",
                        "p99",
                        "max",
                        "late_commands",
                        "held_ticks",
                        "stages_us"
                    ]
                );
                let stages = v["timing"]["latency_us"][0]["stages_us"]
                    .as_object()
                    .unwrap();
                let stages: Vec<&str> = stages.keys().map(String::as_str).collect();
                assert_eq!(stages, Stage::ALL.map(Stage::name), "in the period's order");
            } else {
                assert_eq!(timing, ["wall_s", "loop_s", "ticks_per_s", "fault_events"]);
            }
            let back: LaunchSummary =
                serde_json::from_str(&serde_json::to_string_pretty(&s).unwrap()).unwrap();
            assert_eq!(back, s);
        }
    }

    #[test]
    fn deterministic_differences_name_the_documented_keys() {
        let a = sample(false).summary;
        assert!(deterministic_differences(&a, &a).is_empty());
        let mut b = a.clone();
        b.ticks += 1;
        b.final_.object_position_error_m = None;
        b.sim_time_s = 9.0; // not deterministic across modes: ignored
        assert_eq!(deterministic_differences(&a, &b), ["ticks", "final"]);
    }
}
