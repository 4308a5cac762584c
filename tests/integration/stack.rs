//! The multi-process stack: real processes, real signals, real shared memory.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::Value;
use tandem_messages::NO_COMMAND;
use tandem_runtime::Mode;

use crate::common::{
    self, assert_ends_at_rest, assert_same_as_sim, config, launch, realtime_slot, recorded_states,
    shm_of, summary,
};

fn run_dir(name: &str) -> PathBuf {
    common::run_dir("stack", name)
}

/// iceoryx2 root directories of runs started by `pid`.
fn iceoryx2_roots_of(pid: u32) -> Vec<PathBuf> {
    std::fs::read_dir(std::env::temp_dir().join("tandem"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with(&format!("tdm{pid}x")))
                })
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn lockstep_runs_equal_tandem_sim_for_every_shipped_config() {
    for name in [
        "cooperative",
        "cooperative_course",
        "bimanual",
        "uvms_nodule",
        // 16 arms, the payloads' room: every port and index at its largest.
        "ring16",
    ] {
        let dir = run_dir(&format!("lockstep-{name}"));
        let child = launch(name, &dir, &["--no-record"]).spawn().unwrap();
        let pid = child.id();
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let s = summary(&dir);
        assert_same_as_sim(name, &s);
        assert_eq!(s.mode, Mode::Lockstep);
        for p in &s.processes {
            assert_eq!(p.exit, "exit status: 0", "{name}: {p:?}");
        }
        assert!(
            shm_of(pid).is_empty(),
            "{name} left {:?} in /dev/shm",
            shm_of(pid)
        );
        assert!(
            iceoryx2_roots_of(pid).is_empty(),
            "{name} left its iceoryx2 root"
        );
    }
}

#[test]
fn a_realtime_cooperative_run_moves_the_arms_only_on_one_ticks_commands() {
    let _rt = realtime_slot();
    assert_one_tick_protocol(&run_dir("realtime"));
}

#[test]
fn under_a_cpu_hog_on_every_core_the_arms_still_move_only_together() {
    let _rt = realtime_slot();
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let mut hogs: Vec<_> = (0..cores)
        .map(|_| {
            Command::new("sh")
                .args(["-c", "while :; do :; done"])
                .spawn()
                .unwrap()
        })
        .collect();
    let result = std::panic::catch_unwind(|| assert_one_tick_protocol(&run_dir("hog")));
    for h in &mut hogs {
        let _ = h.kill();
        let _ = h.wait();
    }
    if let Err(e) = result {
        std::panic::resume_unwind(e);
    }
}

/// A real-time cooperative launch in `dir` completes, and its recording shows the arms
/// moving only on one tick's commands while grasped; the summary's stages are measured.
fn assert_one_tick_protocol(dir: &Path) {
    let out = launch("cooperative", dir, &["--mode", "realtime"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(dir);
    assert!(s.summary.completed);
    assert_eq!(s.mode, Mode::Realtime);
    // At 1 kHz the mission takes about 12 700 ticks of 1 ms.
    assert!(s.summary.ticks > 10_000);
    let t = s.timing.realtime.as_ref().expect("real-time timing");
    assert!(t.longest_miss_run <= t.deadline_misses);
    assert_eq!(t.latency_us.len(), 2);

    // The protocol's invariant, from the recording: while grasped, both arms moved on
    // commands of the same state tick, or both were held.
    let (mut grasped, mut moved, mut held) = (0u64, 0u64, [0u64; 2]);
    let mut states = recorded_states(&dir.join("run.mcap"));
    // The last state is the rest after the end (every robot held): not a step of the run.
    states.pop();
    let mut span: Option<(u64, u64)> = None;
    for v in &states {
        if v["object"]["attached"].as_u64() != Some(1) {
            continue;
        }
        let ticks: Vec<u64> = (0..2)
            .map(|r| v["command_tick"][r].as_u64().unwrap())
            .collect();
        let tick = v["header"]["tick"].as_u64().unwrap();
        assert_eq!(
            ticks[0], ticks[1],
            "state {tick}: the arms moved on different ticks"
        );
        grasped += 1;
        span = Some(span.map_or((tick, tick), |(lo, hi)| (lo.min(tick), hi.max(tick))));
        if ticks[0] == NO_COMMAND {
            held.iter_mut().for_each(|h| *h += 1);
        } else {
            assert!(
                ticks[0] < tick,
                "state {tick} from a command of {}",
                ticks[0]
            );
            moved += 1;
        }
    }
    assert!(grasped > 5_000, "{grasped} grasped states");
    assert_ends_at_rest(&dir.join("run.mcap"));
    assert!(
        moved * 10 > grasped * 9,
        "moved on {moved} of {grasped} grasped ticks"
    );
    // Every grasped tick recorded (a logger starved by other load may drop a few states).
    let whole = span.is_some_and(|(lo, hi)| hi - lo + 1 == grasped);
    for (r, l) in t.latency_us.iter().enumerate() {
        // The plant's count agrees with the recording (the grasp tick chose before it).
        if whole {
            assert!(l.held_ticks.abs_diff(held[r]) <= 1, "{l:?} vs {held:?}");
        }
        // Every stage of a cooperative period was measured.
        let b = &l.stages_us;
        for stage in [&b.step, &b.first_pass, &b.command] {
            assert!(stage.p50 > 0.0, "{b:?}");
        }
        for stage in [&b.request, &b.coordinator, &b.second_pass] {
            assert!(stage.p99 > 0.0 && stage.p50 <= stage.p99, "{b:?}");
        }
    }
    // Held together in real time too.
    assert!(s.summary.grasp_stress.unwrap().max_position_m < 1e-3);
}

#[test]
fn the_recording_holds_every_topic_and_one_state_per_tick() {
    let dir = run_dir("mcap");
    let out = launch("cooperative_course", &dir, &[]).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ticks = summary(&dir).summary.ticks;
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let mcap_summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished file has a summary");
    let mut counts = std::collections::BTreeMap::<String, u64>::new();
    let mut state_ticks = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
        let payload = tandem_recording::topics::parse(&m.channel.topic).is_some()
            && m.channel.topic != "/events";
        let encoding = if payload { "cdr" } else { "json" };
        assert_eq!(m.channel.message_encoding, encoding, "{}", m.channel.topic);
        if m.channel.topic == "/plant/state" {
            let v: Value = tandem_recording::encoding::json_of(&m).unwrap();
            state_ticks.push(v["header"]["tick"].as_u64().unwrap());
        }
    }
    for topic in [
        "/plant/state",
        "/mission/phase",
        "/coop/velocity",
        "/command/left",
        "/command/right",
        "/coop/request/left",
        "/coop/request/right",
        "/controller/left/status",
        "/controller/right/status",
        "/tf",
        "/events",
    ] {
        assert!(
            counts.get(topic).copied().unwrap_or(0) > 0,
            "no messages on {topic}: {counts:?}"
        );
    }
    assert_eq!(
        state_ticks,
        (0..=ticks).collect::<Vec<_>>(),
        "one state per tick, in order"
    );
    assert_ends_at_rest(&dir.join("run.mcap"));
    assert_eq!(
        mcap_summary.stats.unwrap().message_count,
        counts.values().sum::<u64>()
    );
    let schemas: Vec<String> = mcap_summary
        .schemas
        .values()
        .map(|s| s.name.clone())
        .collect();
    assert!(
        schemas.contains(&"foxglove.FrameTransforms".to_string())
            && schemas.contains(&"foxglove.Log".to_string())
    );
}

#[test]
fn sim_record_writes_the_same_channels() {
    let dir = run_dir("sim-record");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("sim.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["sim", &config("cooperative_course"), "--record"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success());
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let topics: std::collections::BTreeSet<String> =
        summary.channels.values().map(|c| c.topic.clone()).collect();
    assert!(
        topics.contains("/plant/state")
            && topics.contains("/tf")
            && topics.contains("/coop/velocity")
    );
}

#[test]
fn sigterm_mid_run_stops_in_order_and_leaves_nothing_behind() {
    let _rt = realtime_slot();
    let dir = run_dir("sigterm");
    let child = launch("cooperative", &dir, &["--mode", "realtime"])
        .spawn()
        .unwrap();
    let pid = child.id();
    // Wait until the run is under way: the plant's log exists and the recording grows.
    let until = Instant::now() + Duration::from_secs(20);
    while Instant::now() < until
        && std::fs::metadata(dir.join("run.mcap")).map_or(0, |m| m.len()) < 100_000
    {
        std::thread::sleep(Duration::from_millis(50));
    }
    // SAFETY: signalling our own child.
    unsafe { libc::kill(pid as libc::pid_t, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "orderly stop exits 0: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&dir);
    assert!(!s.summary.completed);
    for p in &s.processes {
        assert_eq!(
            p.exit, "exit status: 0",
            "every child stopped on its own: {p:?}"
        );
    }
    // The recording was finished (it has its summary), and it ends with the plant holding
    // every robot.
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    assert!(mcap::Summary::read(&bytes).unwrap().is_some());
    let mut plant_end = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/events" {
            let v: Value = tandem_recording::encoding::json_of(&m).unwrap();
            if v["name"] == "plant" && v["message"].as_str().unwrap().contains("robots held") {
                plant_end = Some(v);
            }
        }
    }
    assert!(
        plant_end.is_some(),
        "the plant's last word is in the recording"
    );
    assert_ends_at_rest(&dir.join("run.mcap"));
    assert!(shm_of(pid).is_empty(), "left {:?} in /dev/shm", shm_of(pid));
    assert!(iceoryx2_roots_of(pid).is_empty());
}

#[test]
fn two_launches_in_parallel_do_not_interfere() {
    let (a, b) = (run_dir("parallel-a"), run_dir("parallel-b"));
    let ca = launch("cooperative_course", &a, &["--no-record"])
        .spawn()
        .unwrap();
    let cb = launch("bimanual", &b, &["--no-record"]).spawn().unwrap();
    let (oa, ob) = (
        ca.wait_with_output().unwrap(),
        cb.wait_with_output().unwrap(),
    );
    assert!(oa.status.success() && ob.status.success());
    assert_same_as_sim("cooperative_course", &summary(&a));
    assert_same_as_sim("bimanual", &summary(&b));
}

#[test]
fn a_bad_config_starts_nothing() {
    let dir = run_dir("bad");
    let bad = dir.with_extension("toml");
    std::fs::create_dir_all(bad.parent().unwrap()).unwrap();
    std::fs::write(&bad, "[mission]\nname = \"x\"\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("launch")
        .arg(&bad)
        .arg("--run-dir")
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing field"));
    assert!(!dir.join("summary.json").exists());
}

#[test]
fn files_of_a_dead_run_are_removed_and_do_not_block_the_next() {
    // A run whose supervisor (pid 999999999) is long gone left a file behind.
    let stale = "/dev/shm/tdm999999999x0_leftover_node.0_10_0.global_mgmt";
    std::fs::write(stale, b"0123456789abcdef").unwrap();
    let dir = run_dir("stale");
    let out = launch("cooperative_course", &dir, &["--no-record"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(!Path::new(stale).exists(), "the stale file was removed");
}
