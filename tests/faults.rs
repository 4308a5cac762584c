//! Fault injection on the real stack: SIGKILLed processes come back and the mission
//! completes with the object unharmed; a crash loop is given up on; bad commands are never
//! integrated.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::Value;

mod common;
use common::{launch, shm_of, summary};

fn run_dir(name: &str) -> PathBuf {
    common::run_dir("faults", name)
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
            serde_json::from_slice(&m.data).unwrap(),
        ));
    }
    out
}

#[test]
fn killed_controller_coordinator_and_logger_come_back_and_the_mission_completes() {
    let dir = run_dir("kills");
    let child = launch(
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
    )
    .spawn()
    .unwrap();
    let pid = child.id();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&dir);
    assert_eq!(s["completed"], true);
    let faults = s["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 3);
    for f in faults {
        assert_eq!(f["mission_completed"], true);
        assert!(
            f["restart_ms"].as_f64().is_some(),
            "{} came back: {f}",
            f["target"]
        );
        // Transport is under way at 5-9 s: the object must not be stressed by an outage.
        assert!(f["max_grasp_stress_m"].as_f64().unwrap() <= 1e-3, "{f}");
    }
    // The arm left alone is held within the stale limit: its partner's commands stop.
    let left = faults
        .iter()
        .find(|f| f["target"] == "controller.left")
        .unwrap();
    assert!(left["ticks_until_held"].as_u64().unwrap() <= 5, "{left}");
    for p in s["processes"].as_array().unwrap() {
        let want = if ["controller.left", "coordinator", "logger"]
            .contains(&p["name"].as_str().unwrap())
        {
            1
        } else {
            0
        };
        assert_eq!(p["restarts"], want, "{p}");
    }
    assert!(s["grasp_stress"]["max_position_m"].as_f64().unwrap() <= 1e-3);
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
    assert!(shm_of(pid).is_empty());
}

#[test]
fn a_crash_loop_is_given_up_on_with_the_robots_held() {
    let dir = run_dir("crashloop");
    let child = launch(
        "cooperative_course",
        &dir,
        &[
            "--mode",
            "realtime",
            "--inject",
            "crashloop:controller.right@2.0",
            "--max-restarts",
            "3",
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
    assert_eq!(s["completed"], false);
    let plant_end = read_segment(&dir.join("run.mcap"))
        .into_iter()
        .any(|(t, v)| {
            t == "/events"
                && v["name"] == "plant"
                && v["message"].as_str().unwrap().contains("robots held")
        });
    assert!(plant_end, "the plant stopped with every robot held");
    assert!(shm_of(pid).is_empty());
}

#[test]
fn sigterm_while_a_child_is_down_is_still_an_orderly_stop() {
    let dir = run_dir("sigterm-down");
    let child = launch(
        "cooperative_course",
        &dir,
        &[
            "--mode",
            "realtime",
            "--inject",
            "crashloop:coordinator@1.0",
            "--max-restarts",
            "1000",
        ],
    )
    .spawn()
    .unwrap();
    let pid = child.id();
    let until = Instant::now() + Duration::from_secs(20);
    while Instant::now() < until
        && !std::fs::read_to_string(dir.join("coordinator.log")).is_ok_and(|l| !l.is_empty())
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(1500)); // into the crash loop
                                                     // SAFETY: signalling our own child.
    unsafe { libc::kill(pid as libc::pid_t, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(summary(&dir)["processes"]
        .as_array()
        .unwrap()
        .iter()
        .any(|p| p["restarts"].as_u64().unwrap() > 0));
    assert!(shm_of(pid).is_empty(), "left {:?}", shm_of(pid));
}

#[test]
fn a_nan_command_is_never_integrated() {
    // The plant alone, with this test as its only (bad) controller: deterministic.
    use tandem_messages::bus::{Bus, Run, COMMAND, EVENTS, PLANT_STATE};
    let prefix = Run::fresh_prefix();
    let run = Run::new(
        prefix.clone(),
        std::env::temp_dir().join("tandem").join(&prefix),
    );
    let bus = Bus::join(&run, "test").unwrap();
    let services = bus
        .create_all(&["plant".to_string(), "controller.central".to_string()])
        .unwrap();
    let states = bus.inbox(&PLANT_STATE).unwrap();
    let events = bus.inbox(&EVENTS).unwrap();
    let mut commands = bus.outbox(&COMMAND, &["plant".to_string()]).unwrap();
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
