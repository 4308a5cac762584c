//! Fault injection on the real stack: SIGKILLed processes come back and the mission
//! completes with the object unharmed; a crash loop is given up on; bad commands are never
//! integrated.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::Value;
use tandem_messages::Role;
use tandem_runfiles::FaultKind;
use tandem_runfiles::{FaultReport, LaunchSummary};

use crate::common::{self, launch, realtime_slot, shm_of, summary, worst_hold_ticks};

fn run_dir(name: &str) -> PathBuf {
    common::run_dir("faults", name)
}

/// A finished launch: its summary and its stderr.
struct Launched {
    s: LaunchSummary,
    stderr: String,
}

/// Runs `tandem launch CONFIG` with `extra` to the end; its summary, whose fault entries
/// are checked for the documented keys.
fn launched(config: &str, dir: &Path, extra: &[&str]) -> Launched {
    let child = launch(config, dir, extra).spawn().unwrap();
    let pid = child.id();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(shm_of(pid).is_empty(), "left {:?}", shm_of(pid));
    assert_fault_keys(dir);
    Launched {
        s: summary(dir),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Every `faults` entry of the run's summary.json has exactly the documented keys.
fn assert_fault_keys(dir: &Path) {
    #[derive(serde::Deserialize)]
    struct Faults {
        faults: Vec<serde_json::Map<String, Value>>,
    }
    let text = std::fs::read_to_string(dir.join(LaunchSummary::FILE)).unwrap();
    let raw: Faults = serde_json::from_str(&text).unwrap();
    for f in raw.faults {
        let mut keys: Vec<&str> = f.keys().map(|k| k.as_str()).collect();
        keys.sort_unstable();
        assert_eq!(
            keys,
            [
                "at_s",
                "kind",
                "max_grasp_stress_m",
                "mission_completed",
                "restart_ms",
                "target",
                "ticks_until_detected",
                "ticks_until_held"
            ]
        );
    }
}

/// The summary's `faults` entry for `target` (its keys checked by `launched`).
fn fault<'a>(s: &'a LaunchSummary, target: &str) -> &'a FaultReport {
    let role: Role = target.parse().unwrap();
    s.fault_on(&role)
        .unwrap_or_else(|| panic!("no fault on {target}: {:?}", s.faults))
}

fn restarts(s: &LaunchSummary, process: &str) -> u32 {
    s.process(&process.parse().unwrap()).unwrap().restarts
}

/// Messages of an MCAP segment, finished or cut short by a kill.
fn read_segment(path: &Path) -> Vec<(String, Value)> {
    let bytes = std::fs::read(path).unwrap();
    let opts = mcap::read::Options::IgnoreEndMagic;
    let mut out = Vec::new();
    for m in mcap::MessageStream::new_with_options(&bytes, opts.into()).unwrap() {
        let Ok(m) = m else { break }; // a killed writer's open chunk: the rest is lost
        out.push((
            m.channel.topic.clone(),
            tandem_recording::encoding::json_of(&m).unwrap(),
        ));
    }
    out
}

#[test]
fn killed_controller_coordinator_and_logger_come_back_and_the_mission_completes() {
    let _rt = realtime_slot();
    let dir = run_dir("kills");
    // Exit 0 and nothing left in /dev/shm: checked by `launched`.
    let Launched { s, .. } = launched(
        "cooperative",
        &dir,
        &[
            "--mode",
            "realtime",
            "--inject",
            "kill:controller.left@5.0",
            "--inject",
            "kill:coordinator@7.0",
            "--inject",
            "kill:logger@9.0",
        ],
    );
    assert!(s.summary.completed);
    let faults = &s.faults;
    assert_eq!(faults.len(), 3);
    for f in faults {
        assert!(f.mission_completed);
        assert!(f.restart_ms.is_some(), "{} came back: {f:?}", f.target);
        // Transport is under way at 5-9 s: the object must not be stressed by an outage.
        assert!(f.max_grasp_stress_m <= 1e-3, "{f:?}");
    }
    // The arm left alone is held within the stale limit (and the ticks of detection):
    // its partner's commands stop.
    let left = fault(&s, "controller.left");
    let worst = worst_hold_ticks();
    assert!(left.ticks_until_held.unwrap() <= worst, "{left:?}");
    assert!(left.ticks_until_detected.unwrap() <= worst, "{left:?}");
    // The logger's death does not disturb the loop: no run of deadline misses long enough
    // to hold a robot (the stale limit).
    let rt = s.timing.realtime.as_ref().unwrap();
    assert!(rt.longest_miss_run < 5, "{:?}", s.timing);
    for p in &s.processes {
        let restarted = [Role::controller("left"), Role::Coordinator, Role::Logger];
        let want = u32::from(restarted.contains(&p.name));
        assert_eq!(p.restarts, want, "{p:?}");
    }
    assert!(s.summary.grasp_stress.unwrap().max_position_m <= 1e-3);
    // Every segment is readable: the killed logger's up to its last flush, the new one whole.
    let first = read_segment(&dir.join("run.mcap"));
    let second = read_segment(&dir.join("run.1.mcap"));
    let states = |v: &[(String, Value)]| v.iter().filter(|(t, _)| t == "/plant/state").count();
    assert!(
        states(&first) > 7000,
        "the first segment holds the run up to the kill at 9 s"
    );
    assert!(states(&second) > 2000, "the second holds the rest");
    assert!(
        mcap::Summary::read(&std::fs::read(dir.join("run.1.mcap")).unwrap())
            .unwrap()
            .is_some()
    );
}

#[test]
fn a_stopped_controller_is_held_and_resumes_without_a_restart() {
    let _rt = realtime_slot();
    let dir = run_dir("stops");
    // 50 ms, then 500 ms (both under the 1 s hang limit), during transport.
    let Launched { s, .. } = launched(
        "cooperative",
        &dir,
        &[
            "--mode",
            "realtime",
            "--inject",
            "stop:controller.left@4.0+0.05",
            "--inject",
            "stop:controller.right@8.0+0.5",
        ],
    );
    assert!(s.summary.completed);
    let worst = worst_hold_ticks();
    for (target, stopped_ms) in [("controller.left", 50.0), ("controller.right", 500.0)] {
        let f = fault(&s, target);
        assert_eq!(f.kind, FaultKind::Stop);
        assert!(f.mission_completed);
        // Its partner is held as soon as the stopped arm's commands go stale.
        assert!(f.ticks_until_detected.unwrap() <= worst, "{f:?}");
        assert!(f.ticks_until_held.unwrap() <= worst, "{f:?}");
        assert!(f.max_grasp_stress_m <= 1e-3, "{f:?}");
        // Back (heard from) only after SIGCONT; not restarted.
        assert!(f.restart_ms.unwrap() >= stopped_ms, "{f:?}");
        assert_eq!(restarts(&s, target), 0);
    }
    assert!(s.summary.grasp_stress.unwrap().max_position_m <= 1e-3);
}

/// Joint positions of every recorded state, in recording order: (epoch, tick, q of each robot).
fn recorded_joints(path: &Path) -> Vec<(u64, u64, Vec<[f64; 7]>)> {
    read_segment(path)
        .into_iter()
        .filter(|(t, _)| t == "/plant/state")
        .map(|(_, v)| {
            let robots = (0..v["robot_count"].as_u64().unwrap() as usize)
                .map(|r| {
                    let q = v["robots"][r]["q"].as_array().unwrap();
                    std::array::from_fn(|j| q[j].as_f64().unwrap())
                })
                .collect();
            (
                v["header"]["epoch"].as_u64().unwrap(),
                v["header"]["tick"].as_u64().unwrap(),
                robots,
            )
        })
        .collect()
}

#[test]
fn a_killed_plant_resumes_from_its_checkpoint_without_a_jump() {
    let _rt = realtime_slot();
    let dir = run_dir("plant-kill");
    let Launched { s, stderr } = launched(
        "cooperative",
        &dir,
        &["--mode", "realtime", "--inject", "kill:plant@5.0"],
    );
    assert!(s.summary.completed);
    assert_eq!(restarts(&s, "plant"), 1);
    let f = fault(&s, "plant");
    assert!(f.restart_ms.is_some(), "{f:?}");
    assert!(f.max_grasp_stress_m <= 1e-3, "{f:?}");
    assert!(stderr.contains("resuming at tick"));
    let states = recorded_joints(&dir.join("run.mcap"));
    let mission = tandem_missions::Mission::load(common::config("cooperative"), &[]).unwrap();
    let dt = 1.0 / mission.rate_hz;
    let mut resumed = 0;
    for w in states.windows(2) {
        let ((e0, k0, q0), (e1, k1, q1)) = (&w[0], &w[1]);
        if e1 != e0 {
            resumed += 1;
            // The new plant starts from the dead one's last state, exactly.
            assert!(*k1 == *k0 || *k1 == k0 + 1, "resumed at {k1} after {k0}");
            if k1 == k0 {
                assert_eq!(q1, q0, "the resumed state is the checkpoint");
            }
        }
        // No joint moves more than one tick of motion at its velocity limit.
        for (r, (a, b)) in q0.iter().zip(q1).enumerate() {
            let limit = mission.robots[r].model.joint_velocity_limits().unwrap();
            for j in 0..7 {
                let ticks = (k1.saturating_sub(*k0)).max(1) as f64;
                assert!(
                    (b[j] - a[j]).abs() <= limit[j] * dt * ticks + 1e-12,
                    "robot {r} joint {j} jumped {} rad from tick {k0} to {k1}",
                    b[j] - a[j]
                );
            }
        }
    }
    assert_eq!(resumed, 1, "one restart of the plant");
}

#[test]
fn lockstep_survives_every_fault_and_the_run_equals_the_simulation() {
    let dir = run_dir("lockstep-rejoin");
    // Every process killed once; the right controller stopped for longer than the hang
    // limit (killed and restarted), then a real hang's effect, then the rest.
    let kills = [
        "kill:plant@3.0",
        "kill:coordinator@5.0",
        "kill:logger@6.0",
        "stop:controller.right@8.0+2.0",
        "kill:controller.left@10.0",
    ];
    let mut args = Vec::new();
    for k in kills {
        args.extend(["--inject", k]);
    }
    let Launched { s, stderr } = launched("cooperative", &dir, &args);
    assert!(stderr.contains("controller.right hangs"), "{stderr}");
    for target in [
        "plant",
        "coordinator",
        "logger",
        "controller.right",
        "controller.left",
    ] {
        assert_eq!(restarts(&s, target), 1, "{target}");
        let f = fault(&s, target);
        assert!(f.mission_completed);
        assert!(f.restart_ms.is_some(), "{f:?}");
    }
    // Lockstep loses no tick and no state: the very numbers of the uninterrupted simulation.
    common::assert_same_as_sim("cooperative", &s);
}

#[test]
fn a_crash_loop_is_given_up_on_with_the_robots_held() {
    let _rt = realtime_slot();
    let dir = run_dir("crashloop");
    let child = launch(
        "cooperative_course",
        &dir,
        &[
            "--mode",
            "realtime",
            "--inject",
            "crashloop:controller.right@2.0",
            "--set",
            "faults.max_restarts=3",
        ],
    )
    .spawn()
    .unwrap();
    let pid = child.id();
    let out = child.wait_with_output().unwrap();
    assert!(
        !out.status.success(),
        "a crash loop ends the run with an error"
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("gave up on controller.right after 3 restarts"),
        "{err}"
    );
    let s = summary(&dir);
    assert!(!s.summary.completed);
    let plant_end = read_segment(&dir.join("run.mcap"))
        .into_iter()
        .any(|(t, v)| {
            t == "/events"
                && v["name"] == "plant"
                && v["message"].as_str().unwrap().contains("robots held")
        });
    assert!(plant_end, "the plant stopped with every robot held");
    common::assert_ends_at_rest(&dir.join("run.mcap"));
    assert!(shm_of(pid).is_empty());
}

#[test]
fn sigterm_while_a_child_is_down_is_still_an_orderly_stop() {
    let _rt = realtime_slot();
    let dir = run_dir("sigterm-down");
    let child = launch(
        "cooperative_course",
        &dir,
        &[
            "--mode",
            "realtime",
            "--inject",
            "crashloop:coordinator@1.0",
            "--set",
            "faults.max_restarts=1000",
        ],
    )
    .spawn()
    .unwrap();
    let pid = child.id();
    // A second into the crash loop (from 1.0 s; the plant ticks on, the arms held).
    crate::common::wait_for_recorded_tick(&dir, 2000, Duration::from_secs(60));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(pid as libc::pid_t, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(summary(&dir).processes.iter().any(|p| p.restarts > 0));
    assert!(shm_of(pid).is_empty(), "left {:?}", shm_of(pid));
}

#[test]
fn a_nan_command_is_never_integrated() {
    // The plant alone, with this test as its only (bad) controller: deterministic.
    use tandem_bus::{Bus, Run, COMMAND, EVENTS, PLANT_STATE};
    use tandem_messages::Role;
    let prefix = Run::fresh_prefix();
    let run = Run::new(
        prefix.clone(),
        std::env::temp_dir().join("tandem").join(&prefix),
    );
    let bus = Bus::join(&run, &Role::observer("test")).unwrap();
    let services = bus
        .create_all(&[Role::Plant, Role::controller("central")])
        .unwrap();
    let states = bus.inbox(&PLANT_STATE).unwrap();
    let events = bus.inbox(&EVENTS).unwrap();
    let mut commands = bus.outbox(&COMMAND, &[Role::Plant]).unwrap();
    let mut plant = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args([
            "plant",
            "--config",
            &common::config("uvms_nodule"),
            "--run",
            &prefix,
            "--run-root",
        ])
        .arg(&run.root)
        .args(["--mode", "realtime", "--set", "mission.max_time_s=2"])
        .spawn()
        .unwrap();
    let (mut sent, mut refused, mut seen) = (0, 0, 0);
    let until = Instant::now() + Duration::from_secs(20);
    while Instant::now() < until && plant.try_wait().unwrap().is_none() {
        states
            .drain(|s| {
                seen += 1;
                for q in s.robots[0].q {
                    assert!(
                        q.is_finite(),
                        "a NaN reached the joints at tick {}",
                        s.header.tick
                    );
                }
                let mut c = tandem_messages::Command {
                    robot: 0,
                    ..Default::default()
                };
                c.qdot[2] = f64::NAN;
                c.header.tick = s.header.tick;
                commands.send(c).unwrap();
                sent += 1;
            })
            .unwrap();
        events
            .drain(|e| {
                if e.text().contains("non-finite") {
                    refused += 1;
                }
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(plant.wait().unwrap().success());
    drop((commands, states, events, services, bus));
    let _ = run.remove_files();
    assert!(seen > 100 && sent > 100);
    assert!(
        refused > 0,
        "the refused commands are logged as faults ({sent} sent)"
    );
}

#[test]
fn tandem_top_shows_every_process_and_a_restart_live() {
    let _rt = realtime_slot();
    let dir = run_dir("top");
    let stack = launch(
        "cooperative",
        &dir,
        &["--mode", "realtime", "--inject", "kill:controller.left@3.0"],
    )
    .spawn()
    .unwrap();
    // The loop is running, 1.5 s before the kill: top sees it and the restart.
    crate::common::wait_for_recorded_tick(&dir, 1500, Duration::from_secs(60));
    let top = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("top")
        .arg(&dir)
        .args(["--once", "3.5"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&top.stdout).into_owned();
    assert!(
        top.status.success(),
        "{}",
        String::from_utf8_lossy(&top.stderr)
    );
    let out = stack.wait_with_output().unwrap();
    assert!(out.status.success());
    let row = |name: &str| {
        text.lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no row for {name} in\n{text}"))
            .split_whitespace()
            .map(String::from)
            .collect::<Vec<_>>()
    };
    // The plant runs at 1 kHz: its rate column says so.
    let plant_rate: f64 = row("plant")[1].parse().unwrap();
    assert!(plant_rate > 100.0, "{text}");
    for p in ["controller.right", "coordinator", "logger"] {
        assert!(
            row(p)[1].parse::<f64>().unwrap() > 0.0,
            "{p} silent in\n{text}"
        );
    }
    // The killed controller came back with a new epoch while top watched.
    let left = row("controller.left");
    assert_eq!(
        left[left.len() - 4],
        "1",
        "restarts of controller.left in\n{text}"
    );
    // Each arm's period, stage by stage: seven numbers.
    for arm in ["left", "right"] {
        let stages = row(arm)
            .into_iter()
            .filter(|w| w.split('/').count() == 7)
            .find(|w| w.split('/').all(|n| n.parse::<f64>().is_ok()));
        assert!(stages.is_some(), "no stages for {arm} in\n{text}");
    }
    assert!(text.contains("action grasping"), "{text}");
    assert!(
        text.contains("goal1_left"),
        "task activations shown:\n{text}"
    );
}

#[test]
fn the_soak_command_reports_every_fault_and_every_run_equals_the_simulation() {
    let dir = run_dir("soak");
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["soak", &common::config("cooperative_course")])
        .args(["--faults", "4", "--per-run", "2", "--seed", "7", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("soak.json")).unwrap()).unwrap();
    assert_eq!(r["faults_injected"], 4);
    assert_eq!(r["runs"], 2);
    assert_eq!(r["recovered"], 4, "{r}");
    assert_eq!(r["missions_completed"], 2);
    assert_eq!(r["runs_equal_to_simulation"], 2, "{r}");
    assert_eq!(r["faults"].as_array().unwrap().len(), 4);
}
