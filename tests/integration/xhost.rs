//! Across hosts: two supervisors, `base` (plant, coordinator, logger, left arm) and `right`
//! (right arm), each in its own mount namespace with private tmpfs on /dev/shm and on the
//! iceoryx2 root, so that only loopback networking joins them (their bridges over Zenoh).
//! Needs `unshare --mount` (root, as in CI); elsewhere each test says it is skipped.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

use tandem_messages::Role;
use tandem_supervisor::files::{BridgeReport, HostSummary, LaunchSummary};

use crate::common::{assert_same_as_sim, config, realtime_slot};

/// Whether this user may make a mount namespace with its own /dev/shm.
pub(crate) fn unshare_permitted() -> bool {
    Command::new("unshare")
        .args(["--mount", "--propagation", "private", "sh", "-c"])
        .arg("mount -t tmpfs tmpfs /dev/shm")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Skips the test (with the reason on stderr) where namespaces are not permitted.
macro_rules! needs_unshare {
    () => {
        if !$crate::xhost::unshare_permitted() {
            eprintln!(
                "skipped: `unshare --mount` with a tmpfs on /dev/shm is not permitted here \
                 (run as root, as CI does, to test two hosts on one machine)"
            );
            return;
        }
    };
}
pub(crate) use needs_unshare;

fn run_dir(name: &str) -> PathBuf {
    crate::common::run_dir("xhost", name)
}

/// The shipped deployment with this test's own ports and name: tests run at once.
fn deployment(dir: &Path, slot: u16) -> PathBuf {
    let shipped = format!(
        "{}/configs/deploy/two_hosts.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(shipped).unwrap();
    let base = 20_000 + (std::process::id() % 2_000) as u16 * 10 + slot * 2;
    let text = text
        .replace("7447", &base.to_string())
        .replace("7448", &(base + 1).to_string())
        .replace(
            "name = \"two_hosts\"",
            &format!("name = \"xhost{}_{slot}\"", std::process::id()),
        );
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("deploy.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// `tandem launch` of `host` in its own mount namespace: private /dev/shm and iceoryx2
/// root (where every run's root is made: `$TMPDIR/tandem`).
pub(crate) fn host(name: &str, deploy: &Path, dir: &Path, extra: &[&str]) -> Child {
    let roots = std::env::temp_dir().join("tandem");
    std::fs::create_dir_all(&roots).unwrap();
    Command::new("unshare")
        .args(["--mount", "--propagation", "private", "sh", "-c"])
        .arg(r#"mount -t tmpfs tmpfs /dev/shm && mount -t tmpfs tmpfs "$0" && exec "$@""#)
        .arg(&roots)
        .arg(env!("CARGO_BIN_EXE_tandem"))
        .arg("launch")
        .arg(config("cooperative"))
        .arg("--deploy")
        .arg(deploy)
        .args(["--host", name, "--run-dir"])
        .arg(dir.join(name))
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Both hosts of a run (`base_extra` for the plant's host), to their ends.
fn two_hosts(name: &str, slot: u16, both: &[&str], base_extra: &[&str]) -> (PathBuf, Output) {
    let dir = run_dir(name);
    let deploy = deployment(&dir, slot);
    let right = host("right", &deploy, &dir, both);
    let extra: Vec<&str> = both.iter().chain(base_extra).copied().collect();
    let base = host("base", &deploy, &dir, &extra)
        .wait_with_output()
        .unwrap();
    let right = right.wait_with_output().unwrap();
    let text = |o: &Output| String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        base.status.success(),
        "base failed:\n{}\nright:\n{}",
        text(&base),
        text(&right)
    );
    assert!(right.status.success(), "right failed:\n{}", text(&right));
    let host = HostSummary::read(&dir.join("right")).unwrap();
    assert!(
        host.plant_finished,
        "the plant's end reached the right host"
    );
    let names: Vec<String> = host.processes.iter().map(|p| p.name.to_string()).collect();
    assert_eq!(names, ["bridge", "controller.right"]);
    (dir, base)
}

pub(crate) fn summary(dir: &Path) -> LaunchSummary {
    LaunchSummary::read(&dir.join("base")).unwrap()
}

#[test]
fn lockstep_across_hosts_equals_tandem_sim() {
    needs_unshare!();
    // Two hosts' stacks and bridges load both cores: not beside a real-time run.
    let _rt = realtime_slot();
    let (dir, _) = two_hosts("lockstep", 0, &[], &[]);
    let s = summary(&dir);
    assert_same_as_sim("cooperative", &s);
    let names: Vec<String> = s.processes.iter().map(|p| p.name.to_string()).collect();
    assert_eq!(
        names,
        [
            "logger",
            "bridge",
            "coordinator",
            "controller.left",
            "plant"
        ]
    );
    // Each host writes its own processes' logs.
    assert!(dir.join("right/controller.right.log").exists());
    assert!(!dir.join("base/controller.right.log").exists());
}

#[test]
fn realtime_across_hosts_completes_with_the_grasp_stress_under_a_tenth_of_a_mm() {
    needs_unshare!();
    let _rt = realtime_slot();
    // No logger: it runs at normal priority, which the real-time processes of two hosts
    // on one machine's two cores starve (its hang limit is issue 14's).
    let (dir, _) = two_hosts("realtime", 1, &["--mode", "realtime", "--no-record"], &[]);
    let s = summary(&dir);
    assert!(s.summary.completed);
    let stress = s.summary.grasp_stress.expect("an object").max_position_m;
    assert!(stress <= 1e-4, "grasp stress {stress} m");
    let rt = s.timing.realtime.as_ref().expect("real-time timing");
    let robots: Vec<&str> = rt.latency_us.iter().map(|r| r.robot.as_str()).collect();
    assert_eq!(
        robots,
        ["left", "right"],
        "each arm's latency, the right one across"
    );
    // The hops across the bridge, each way: the right arm's commands to the plant's host,
    // the states to the right arm's.
    let streams = |r: &BridgeReport| -> Vec<(String, u64)> {
        r.streams
            .iter()
            .map(|h| (h.stream.clone(), h.samples))
            .collect()
    };
    let base = streams(s.bridge.as_ref().expect("the base bridge's report"));
    let right = HostSummary::read(&dir.join("right")).unwrap();
    let right = streams(right.bridge.as_ref().expect("the right bridge's report"));
    for (want, got) in [("command.right", &base), ("plant/state", &right)] {
        let n = got.iter().find(|(s, _)| s == want).map(|(_, n)| *n);
        assert!(
            n.is_some_and(|n| n > s.summary.ticks / 2),
            "{want}: {got:?}"
        );
    }
}

#[test]
fn a_killed_bridge_holds_the_arms_restarts_and_the_mission_completes() {
    needs_unshare!();
    let _rt = realtime_slot();
    let (dir, _) = two_hosts(
        "kill",
        2,
        &["--mode", "realtime", "--no-record"],
        &["--inject", "kill:bridge@6"],
    );
    let s = summary(&dir);
    assert!(s.summary.completed);
    let bridge = s.process(&Role::Bridge).unwrap();
    assert_eq!(bridge.restarts, 1);
    let f = s.fault_on(&Role::Bridge).unwrap();
    let stale = tandem_missions::Mission::load(config("cooperative"), &[])
        .unwrap()
        .faults
        .stale_ticks;
    let held = f.ticks_until_held.expect("the arms were held");
    assert!(
        held <= stale + 1,
        "held after {held} ticks, stale limit {stale}"
    );
    assert!(f.restart_ms.is_some(), "the bridge came back");
    let stress = s.summary.grasp_stress.expect("an object").max_position_m;
    assert!(
        stress <= 1e-3,
        "grasp stress {stress} m after a bridge kill"
    );
}
