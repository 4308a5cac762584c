//! Across hosts: two supervisors, `base` (plant, coordinator, logger, left arm) and `right`
//! (right arm), each in its own mount namespace with private tmpfs on /dev/shm and on the
//! iceoryx2 root, so that only loopback networking joins them (their bridges over Zenoh).
//! Needs `unshare --mount` (root, as in CI); elsewhere each test says it is skipped.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use tandem_messages::Role;
use tandem_runfiles::{BridgeReport, HostSummary, LaunchSummary};

use crate::common::{assert_same_as_sim, config, output_within, realtime_slot, worst_hold_ticks};
use crate::link::{Cut, Link, Report};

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

/// Far beyond any of these runs (each ends within a minute on a loaded machine): a host
/// still running then is hung, and its test fails instead of holding the suite.
pub(crate) const HANG: Duration = Duration::from_secs(240);

fn run_dir(name: &str) -> PathBuf {
    crate::common::run_dir("xhost", name)
}

/// The port `base` listens on in test `slot`'s deployment (`right`'s is the next).
fn base_port(slot: u16) -> u16 {
    20_000 + (std::process::id() % 2_000) as u16 * 16 + slot * 2
}

/// The shipped deployment with this test's own ports and name: tests run at once.
fn deployment(dir: &Path, slot: u16) -> PathBuf {
    let shipped = format!(
        "{}/configs/deploy/two_hosts.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(shipped).unwrap();
    let base = base_port(slot);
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
    host_of("cooperative", name, deploy, dir, extra)
}

/// [`host`] of the mission `config_name`.
pub(crate) fn host_of(
    config_name: &str,
    name: &str,
    deploy: &Path,
    dir: &Path,
    extra: &[&str],
) -> Child {
    let roots = std::env::temp_dir().join("tandem");
    std::fs::create_dir_all(&roots).unwrap();
    let mut cmd = Command::new("unshare");
    cmd.args(["--mount", "--propagation", "private", "sh", "-c"])
        .arg(r#"mount -t tmpfs tmpfs /dev/shm && mount -t tmpfs tmpfs "$0" && exec "$@""#)
        .arg(&roots)
        .arg(env!("CARGO_BIN_EXE_tandem"))
        .arg("launch")
        .arg(config(config_name))
        .arg("--deploy")
        .arg(deploy)
        .args(["--host", name, "--run-dir"])
        .arg(dir.join(name))
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    crate::common::behind_real_time(&mut cmd, extra);
    cmd.spawn().unwrap()
}

/// Both hosts of a run (`base_extra` for the plant's host), to their ends.
fn two_hosts(name: &str, slot: u16, both: &[&str], base_extra: &[&str]) -> (PathBuf, Output) {
    let dir = run_dir(name);
    let deploy = deployment(&dir, slot);
    ends_of_two_hosts(&dir, &deploy, ("cooperative", both), base_extra)
}

/// Both hosts of a run of the cooperative mission, `right` connecting to `base` through a
/// [`Link`] that `cut` schedules its cut on (before either host starts), each host's Zenoh
/// configured by `zenoh` (json5) if given; what the link did.
fn two_hosts_through_a_link(
    name: &str,
    slot: u16,
    (mode, zenoh): (&[&str], Option<&str>),
    cut: impl FnOnce(&Link),
) -> (PathBuf, Report) {
    mission_across_a_link("cooperative", (name, slot), (mode, zenoh), cut)
}

/// [`two_hosts_through_a_link`] of the mission `config_name`.
pub(crate) fn mission_across_a_link(
    config_name: &str,
    (name, slot): (&str, u16),
    (mode, zenoh): (&[&str], Option<&str>),
    cut: impl FnOnce(&Link),
) -> (PathBuf, Report) {
    let dir = run_dir(name);
    let deploy = deployment(&dir, slot);
    let port = base_port(slot);
    let link = Link::to(([127, 0, 0, 1], port).into());
    let mut text = std::fs::read_to_string(&deploy).unwrap();
    let direct = format!("connect = [\"tcp/127.0.0.1:{port}\"]");
    assert!(text.contains(&direct), "{text}");
    let through = format!("connect = [\"tcp/127.0.0.1:{}\"]", link.port());
    text = text.replace(&direct, &through);
    if let Some(zenoh) = zenoh {
        std::fs::write(dir.join("zenoh.json5"), zenoh).unwrap();
        text = text.replace(
            "\n[[hosts]]\n",
            "\n[[hosts]]\nzenoh_config = \"zenoh.json5\"\n",
        );
    }
    std::fs::write(&deploy, text).unwrap();
    cut(&link);
    ends_of_two_hosts(&dir, &deploy, (config_name, mode), &[]);
    (dir, link.report())
}

/// Runs `right`, then `base`, to their ends; checks that both succeeded and that the
/// plant's end reached `right`.
fn ends_of_two_hosts(
    dir: &Path,
    deploy: &Path,
    (config_name, both): (&str, &[&str]),
    base_extra: &[&str],
) -> (PathBuf, Output) {
    let right = host_of(config_name, "right", deploy, dir, both);
    let extra: Vec<&str> = both.iter().chain(base_extra).copied().collect();
    let base = host_of(config_name, "base", deploy, dir, &extra);
    let base = output_within(base, HANG, "base");
    let right = output_within(right, HANG, "right");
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
    (dir.to_path_buf(), base)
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

/// The recording of a run across hosts holds every plant state (0..=`ticks`, the last one
/// at rest) and every message of every publisher, the right arm's from across the bridge:
/// each topic's sequence numbers run whole from 0, once each. Else what is missing.
fn recorded_whole(path: &Path, ticks: u64) -> Result<(), String> {
    let bytes = std::fs::read(path).unwrap();
    let mut states = Vec::new();
    let mut seqs = std::collections::BTreeMap::<(String, u64), Vec<u64>>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: serde_json::Value = tandem_recording::encoding::json_of(&m).unwrap();
        let Some(h) = tandem_recording::header_of(&v) else {
            continue;
        };
        if m.channel.topic == "/plant/state" {
            states.push(h.tick);
        }
        let key = (m.channel.topic.clone(), h.epoch);
        seqs.entry(key).or_default().push(h.seq);
    }
    states.sort_unstable();
    if states != (0..=ticks).collect::<Vec<u64>>() {
        return Err(format!(
            "every plant state, once: {} states for 0..={ticks}",
            states.len()
        ));
    }
    for arm in ["left", "right"] {
        let topic = format!("/command/{arm}");
        assert!(seqs.keys().any(|(t, _)| *t == topic), "no {topic}");
    }
    for ((topic, _), mut got) in seqs {
        got.sort_unstable();
        let whole: Vec<u64> = (0..got.len() as u64).collect();
        if got != whole {
            let first = got.iter().zip(&whole).position(|(a, b)| a != b);
            let around = first.map(|i| &got[i.saturating_sub(2)..(i + 3).min(got.len())]);
            return Err(format!(
                "{topic}: {} recorded, not 0..{} (seqs around the first gap: {around:?})",
                got.len(),
                got.len()
            ));
        }
    }
    crate::common::assert_ends_at_rest(path);
    Ok(())
}

#[test]
fn realtime_across_hosts_completes_with_the_grasp_stress_under_a_tenth_of_a_mm() {
    needs_unshare!();
    let _rt = realtime_slot();
    // Recorded: the logger on base keeps up beside two hosts' real-time processes. A logger
    // starved by other load (a lockstep stack of another test on the two cores) loses
    // messages: launched again, at most three times, as the replay tests do.
    let mut attempt = 0;
    let (dir, s) = loop {
        let (dir, _) = two_hosts("realtime", 1, &["--mode", "realtime"], &[]);
        let s = summary(&dir);
        assert!(s.summary.completed);
        match recorded_whole(&dir.join("base/run.mcap"), s.summary.ticks) {
            Err(why) if attempt < 2 => {
                eprintln!("launch {attempt}: the recording lost messages ({why}), again");
                attempt += 1;
            }
            Err(why) => panic!("{why}"),
            Ok(()) => break (dir, s),
        }
    };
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
    let held = f.ticks_until_held.expect("the arms were held");
    assert!(held <= worst_hold_ticks(), "held after {held} ticks");
    assert!(f.restart_ms.is_some(), "the bridge came back");
    let stress = s.summary.grasp_stress.expect("an object").max_position_m;
    assert!(
        stress <= 1e-3,
        "grasp stress {stress} m after a bridge kill"
    );
}

/// Bytes the link carries from `base` to `right` per tick, about (the state, the phase and,
/// in cooperative ticks, the cooperative velocity, with Zenoh's framing; measured through
/// a link: 1,060 in lockstep, 1,195 in real time; the unused robots' entries and the
/// kinematic plant's empty force and physics blocks do not cross: `wire::encode_into`).
const DOWN_PER_TICK: f64 = 1_100.0;

/// The bytes down by mission time `s` at `ticks_per_s` ticks a mission second (lockstep:
/// 1 / dt, real time: rate_hz): a point of the mission whatever the load. At 6 s the
/// object is carried (grasping from 3.4 s to the end at 12.8 s).
pub(crate) fn down_at(s: f64, ticks_per_s: f64) -> u64 {
    (s * ticks_per_s * DOWN_PER_TICK) as u64
}

/// Samples a bridge sends again per topic when its peer reappears, at least: the newest two
/// of each of two senders (`tandem_bridge::Recent` keeps two per sender of 16).
const KEPT: u64 = 4;

/// The topics each bridge sends that every tick carries (from `base`: the state, the phase,
/// the cooperative velocity; from `right`: the command, the status, the request).
const DATA_TOPICS: u64 = 3;

/// Both bridges' reports: `base`'s (in the summary) and `right`'s (in its host.json).
fn bridges(dir: &Path) -> [BridgeReport; 2] {
    let base = summary(dir).bridge.expect("the base bridge's report");
    let right = HostSummary::read(&dir.join("right")).unwrap();
    [base, right.bridge.expect("the right bridge's report")]
}

/// Each bridge sent its peer the recent samples again on reconnection (a full ring of
/// each data topic: in an uncut run both count 0), and dropped some of its peer's that had
/// arrived before the cut.
pub(crate) fn assert_reconnected(dir: &Path, link: &Report) {
    assert!(link.cut_at.is_some(), "the link was never cut: {link:?}");
    assert!(link.connections >= 2, "no reconnection: {link:?}");
    for b in bridges(dir) {
        assert!(b.resent >= KEPT * DATA_TOPICS, "{b:?}");
        assert!(b.duplicates_dropped > 0, "{b:?}");
    }
}

/// The most grasp stress a cut link may leave on the kinematic plant: 1 mm, the goal for a
/// bridge kill.
pub(crate) const CUT_STRESS_M: f64 = 1e-3;

/// Real time: the mission completed, grasp stress at most `max_stress_m`, and both arms
/// held through the cut (`cut_ticks`, at least half of them; an uncut run holds them a
/// few ticks at most).
pub(crate) fn assert_held_through_the_cut(dir: &Path, link: &Report, max_stress_m: f64) {
    assert!(link.cut_at.is_some(), "the link was never cut: {link:?}");
    let s = summary(dir);
    assert!(s.summary.completed);
    let stress = s.summary.grasp_stress.expect("an object").max_position_m;
    assert!(
        stress <= max_stress_m,
        "grasp stress {stress} m after a cut link"
    );
    let rate = tandem_missions::Mission::load(config("cooperative"), &[])
        .unwrap()
        .rate_hz;
    let cut_ticks = (link.cut_for.unwrap().as_secs_f64() * rate) as u64;
    let held = crate::common::held_per_arm(&s);
    eprintln!("cut {cut_ticks} ticks, held {held:?}, grasp stress {stress} m, link {link:?}");
    assert_eq!(held.len(), 2, "{held:?}");
    for (robot, ticks) in held {
        assert!(
            ticks >= cut_ticks / 2,
            "{robot} held {ticks} ticks through a cut of {cut_ticks}"
        );
    }
}

#[test]
fn lockstep_across_a_reset_link_equals_tandem_sim() {
    needs_unshare!();
    let _rt = realtime_slot();
    // Mid-carry, for long enough that both sessions close and `right` connects again
    // (closed meanwhile): the resend on reconnection must make up for what was lost.
    let (dir, link) = two_hosts_through_a_link("reset", 3, (&[], None), |l| {
        l.cut_after(down_at(6.0, 200.0), Cut::Reset, Duration::from_millis(500));
    });
    assert_same_as_sim("cooperative", &summary(&dir));
    assert_reconnected(&dir, &link);
}

#[test]
fn realtime_across_a_blackholed_link_holds_every_arm_and_completes() {
    needs_unshare!();
    let _rt = realtime_slot();
    // A second, within Zenoh's lease (10 s): the session lives through it, TCP delivers
    // what waited, nothing is lost or sent again.
    let (dir, link) = two_hosts_through_a_link("blackhole", 4, (REALTIME, None), |l| {
        l.cut_after(down_at(6.0, 1000.0), Cut::Blackhole, Duration::from_secs(1));
    });
    assert_held_through_the_cut(&dir, &link, CUT_STRESS_M);
    assert_eq!(link.connections, 1, "{link:?}");
    for b in bridges(&dir) {
        assert_eq!((b.resent, b.duplicates_dropped), (0, 0), "{b:?}");
    }
}

/// Zenoh's lease shortened to 1 s (its default is 10 s): a longer cut closes the sessions.
pub(crate) const SHORT_LEASE: &str =
    "{ transport: { link: { tx: { lease: 1000, keep_alive: 4 } } } }";

#[test]
fn realtime_across_a_link_blackholed_beyond_the_lease_reconnects_and_completes() {
    needs_unshare!();
    let _rt = realtime_slot();
    let (dir, link) = two_hosts_through_a_link("lease", 5, (REALTIME, Some(SHORT_LEASE)), |l| {
        l.cut_after(down_at(6.0, 1000.0), Cut::Blackhole, Duration::from_secs(3));
    });
    assert_held_through_the_cut(&dir, &link, CUT_STRESS_M);
    assert_reconnected(&dir, &link);
}

/// Real time without recording (as the other real-time tests across hosts).
pub(crate) const REALTIME: &[&str] = &["--mode", "realtime", "--no-record"];

/// `launch --view` on the host without the plant: its view joins that host's run and
/// serves the states that cross from base, the arms in 3D where `tandem kin` puts them.
#[test]
fn a_view_on_the_host_without_the_plant_serves_the_run() {
    needs_unshare!();
    let _rt = realtime_slot();
    let dir = run_dir("view");
    let deploy = deployment(&dir, 2);
    let port = 30_000 + (std::process::id() % 2_000) as u16 * 2;
    let bind = format!("127.0.0.1:{port}");
    let with_view: Vec<&str> = REALTIME.iter().copied().chain(["--view", &bind]).collect();
    let right = host("right", &deploy, &dir, &with_view);
    let base = host("base", &deploy, &dir, REALTIME);
    let (mut socket, channels) = crate::view::handshake_when_up(port);
    let seen = crate::view::watch(&mut socket, &channels, Duration::from_secs(3));
    drop(socket);
    let base = output_within(base, HANG, "base");
    let right = output_within(right, HANG, "right");
    let err = |o: &Output| String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(base.status.success(), "{}", err(&base));
    assert!(right.status.success(), "{}", err(&right));
    assert!(
        seen.states.len() > 30,
        "{} states in 3 s",
        seen.states.len()
    );
    crate::view::assert_link7_is_kins(&seen);
    assert!(summary(&dir).summary.completed);
}

#[test]
fn lockstep_across_a_link_cut_from_the_start_equals_tandem_sim() {
    needs_unshare!();
    let _rt = realtime_slot();
    // `right` reaches `base` only once base's plant has published its first state and the
    // phase: right's controller starts after they crossed (as when base starts first).
    let (dir, link) = two_hosts_through_a_link("start", 6, (&[], None), |l| {
        l.cut_after(0, Cut::Reset, Duration::from_millis(1500));
    });
    assert_same_as_sim("cooperative", &summary(&dir));
    assert!(link.closed > 0, "the link was never cut: {link:?}");
}
