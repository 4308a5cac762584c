//! Helpers shared by the tests that run the stack as processes.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use serde_json::Value;
use tandem_missions::Summary;
use tandem_runfiles::{deterministic_differences, LaunchSummary};

/// Path of a shipped config.
pub fn config(name: &str) -> String {
    format!("{}/configs/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

/// The most ticks a real-time fault of `cooperative` may take to be detected and to
/// hold the arms: its stale limit, plus the tick of detection and the tick in progress
/// (docs/RELIABILITY.md, the soak's "worst hold latency"). A loaded machine reaches it.
pub fn worst_hold_ticks() -> u64 {
    let m = tandem_missions::Mission::load(config("cooperative"), &[]).unwrap();
    m.faults.stale_ticks + 2
}

/// A fresh run directory for test `suite`/`name` of this process.
pub fn run_dir(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tandem-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `tandem launch CONFIG --run-dir DIR extra...`, output piped.
pub fn launch(config_name: &str, dir: &Path, extra: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tandem"));
    cmd.arg("launch")
        .arg(config(config_name))
        .arg("--run-dir")
        .arg(dir)
        .args(extra);
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    behind_real_time(&mut cmd, extra);
    cmd
}

/// A lockstep stack runs flat out on both cores: at nice 0 it starved a real-time stack's
/// logger (nice -5) of another test running in parallel, which then lost messages. So a
/// lockstep launch of a test runs at nice 10 (its children inherit it); real time as is.
pub fn behind_real_time(cmd: &mut Command, args: &[&str]) {
    use std::os::unix::process::CommandExt;
    if args.contains(&"realtime") {
        return;
    }
    // SAFETY: nice(2) is async-signal-safe and touches only the child about to exec.
    unsafe {
        cmd.pre_exec(|| {
            libc::nice(10);
            Ok(())
        });
    }
}

/// The tick of the last plant state in a recording being written, reading only the
/// states' headers: parsing every message of a growing file each poll took longer than
/// the run on two cores busy with its real-time processes, and the wait outlived it.
pub fn last_recorded_tick(path: &Path) -> Option<u64> {
    #[derive(serde::Deserialize)]
    struct Headed {
        header: tandem_messages::Header,
    }
    let bytes = std::fs::read(path).ok()?;
    let mut last = None;
    for m in mcap::MessageStream::new(&bytes).ok()? {
        let Ok(m) = m else { break };
        if m.channel.topic == "/plant/state" {
            if let Ok(h) = tandem_recording::encoding::json_of(&m)
                .map_err(|e| e.to_string())
                .and_then(|v| serde_json::from_value::<Headed>(v).map_err(|e| e.to_string()))
            {
                last = last.max(Some(h.header.tick));
            }
        }
    }
    last
}

/// Waits until the launch in `dir` has recorded the plant state of `tick` (the loop is
/// running: `run.json` comes before any process has started), for at most `limit`.
pub fn wait_for_recorded_tick(dir: &Path, tick: u64, limit: Duration) {
    let until = std::time::Instant::now() + limit;
    while last_recorded_tick(&dir.join("run.mcap")).is_none_or(|k| k < tick) {
        assert!(
            std::time::Instant::now() < until,
            "no state of tick {tick} recorded in {} s",
            limit.as_secs()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The run info of the launch in `dir`, once it wrote it (before its processes start).
pub fn run_info(dir: &Path) -> tandem_runfiles::RunInfo {
    let until = std::time::Instant::now() + Duration::from_secs(30);
    loop {
        if let Ok(info) = tandem_runfiles::RunInfo::read(dir) {
            return info;
        }
        assert!(
            std::time::Instant::now() < until,
            "no run.json in {}",
            dir.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A hang guard, not a measure: what `child` wrote once it ended, or a failure naming
/// `what` if it is still running after `limit` (it is then stopped, its output kept), so
/// that a run that never ends fails its test rather than the whole suite.
pub fn output_within(child: Child, limit: Duration, what: &str) -> Output {
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    if let Ok(out) = rx.recv_timeout(limit) {
        return out.unwrap();
    }
    let pid = libc::pid_t::try_from(pid).unwrap();
    for (signal, grace) in [(libc::SIGTERM, 20), (libc::SIGKILL, 5)] {
        // SAFETY: kill(2) has no memory effects; `pid` is our child, reaped only by the
        // thread above, which has not returned.
        unsafe { libc::kill(pid, signal) };
        if let Ok(out) = rx.recv_timeout(Duration::from_secs(grace)) {
            let out = out.unwrap();
            panic!(
                "{what} was still running after {} s (stopped):\n{}",
                limit.as_secs(),
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
    panic!(
        "{what} was still running after {} s, even after SIGKILL",
        limit.as_secs()
    );
}

/// Each arm's ticks held by the plant in a real-time run: (robot, ticks).
pub fn held_per_arm(s: &LaunchSummary) -> Vec<(String, u64)> {
    let rt = s.timing.realtime.as_ref().expect("real-time timing");
    rt.latency_us
        .iter()
        .map(|r| (r.robot.clone(), r.held_ticks))
        .collect()
}

/// The run's summary.json.
pub fn summary(dir: &Path) -> LaunchSummary {
    LaunchSummary::read(dir).unwrap_or_else(|e| panic!("{e}: {:?}", std::error::Error::source(&e)))
}

/// Files of runs started by `pid` still in /dev/shm.
pub fn shm_of(pid: u32) -> Vec<String> {
    tandem_bus::shm_files_with_prefix(&format!("tdm{pid}x"))
}

/// `tandem sim` of the same binary: the processes and the simulation must agree bit for bit
/// (another build of the same code, such as this test's, may round differently).
pub fn sim_summary(config_name: &str) -> Summary {
    let path = std::env::temp_dir().join(format!(
        "tandem-stack-{}-sim-{config_name}.json",
        std::process::id()
    ));
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["sim", &config(config_name), "--summary-json"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success());
    tandem_runfiles::read(&path, "tandem sim summary").unwrap()
}

/// The keys of a launch's summary that must equal `tandem sim`'s.
pub fn assert_same_as_sim(config_name: &str, got: &LaunchSummary) {
    let want = sim_summary(config_name);
    let differ = deterministic_differences(&got.summary, &want);
    assert!(
        differ.is_empty(),
        "{config_name}: {differ:?} differ from tandem sim:\n{:?}\n{want:?}",
        got.summary
    );
}

/// One real-time stack at a time: two at SCHED_FIFO on two cores would time each other.
static REALTIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Held by every test that runs a real-time stack.
pub fn realtime_slot() -> std::sync::MutexGuard<'static, ()> {
    REALTIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// The recording's last plant state has every robot at rest: held, zero velocity, and it
/// is the newest tick recorded.
pub fn assert_ends_at_rest(path: &Path) {
    let states = recorded_states(path);
    let last = states.last().expect("states recorded");
    let tick = |v: &Value| v["header"]["tick"].as_u64().unwrap();
    assert_eq!(tick(last), states.iter().map(tick).max().unwrap());
    for r in 0..last["robot_count"].as_u64().unwrap() as usize {
        let robot = &last["robots"][r];
        assert_eq!(robot["held"], 1, "robot {r} not held at the end: {robot}");
        let moving = robot["qdot"]
            .as_array()
            .unwrap()
            .iter()
            .chain(robot["vehicle_velocity"].as_array().unwrap())
            .any(|v| v.as_f64() != Some(0.0));
        assert!(!moving, "robot {r} moving at the end: {robot}");
    }
}

/// Every recorded plant state, as JSON.
pub fn recorded_states(path: &Path) -> Vec<Value> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == "/plant/state")
        .map(|m| tandem_recording::encoding::json_of(&m).unwrap())
        .collect()
}
