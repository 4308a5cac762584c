//! `tandem record`: recorders attached to a running stack as observers.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use serde_json::Value;
use tandem_runfiles::RunInfo;

use crate::common::{self, launch, realtime_slot, shm_of, summary};

fn run_dir(name: &str) -> PathBuf {
    common::run_dir("record", name)
}

/// `tandem record DIR args...`, output piped.
fn record(dir: &Path, args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tandem"));
    cmd.arg("record").arg(dir).args(args);
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd
}

fn wait(child: Child) -> Output {
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The plant-state ticks of a recording, read with the standard reader (every message must
/// decode), and whether it carries the mission metadata.
fn state_ticks(path: &Path) -> (Vec<u64>, bool) {
    let bytes = std::fs::read(path).unwrap();
    let mut ticks = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/plant/state" {
            let v: Value = tandem_recording::encoding::json_of(&m).unwrap();
            ticks.push(v["header"]["tick"].as_u64().unwrap());
        }
    }
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished file has a summary");
    let has_mission = summary
        .metadata_indexes
        .iter()
        .any(|m| m.name == tandem_recording::MISSION_METADATA);
    (ticks, has_mission)
}

/// One state per tick from the first recorded to the last, but for the states the
/// recorder said it dropped (`stderr`): an observer at normal priority with a 128-state
/// buffer may fall behind on a loaded machine, and must say so.
fn assert_contiguous(name: &str, ticks: &[u64], stderr: &str) {
    assert!(!ticks.is_empty(), "{name}: no states");
    let (first, last) = (ticks[0], ticks[ticks.len() - 1]);
    assert!(
        ticks.windows(2).all(|w| w[0] < w[1]),
        "{name}: in order, once each"
    );
    let missing = (last - first + 1) - ticks.len() as u64;
    let said = stderr
        .lines()
        .find_map(|l| l.strip_prefix("fell behind: "))
        .and_then(|l| l.split_whitespace().next()?.parse::<u64>().ok())
        .unwrap_or(0);
    assert_eq!(
        missing, said,
        "{name}: states missing from {first} to {last}, and the states it said it dropped"
    );
}

#[test]
fn two_recorders_attach_to_a_realtime_run_and_one_is_interrupted() {
    let _rt = realtime_slot();
    let dir = run_dir("attach");
    let mut stack = launch("cooperative", &dir, &["--mode", "realtime"])
        .spawn()
        .unwrap();
    let launch_pid = stack.id();
    while !dir.join(RunInfo::FILE).exists() {
        assert!(
            stack.try_wait().unwrap().is_none(),
            "the launch ended early"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // Mid-run, from what the run's logger recorded (run.json comes before the processes).
    crate::common::wait_for_recorded_tick(&dir, 2000, Duration::from_secs(60));
    let (full_path, cut_path) = (dir.join("full.mcap"), dir.join("cut.mcap"));
    let full = record(&dir, &["--out", full_path.to_str().unwrap()])
        .spawn()
        .unwrap();
    let cut = record(&dir, &["--out", cut_path.to_str().unwrap()])
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    // SAFETY: kill(2) on the pid of our own child, which has not been waited for yet.
    assert_eq!(unsafe { libc::kill(cut.id() as i32, libc::SIGINT) }, 0);
    let cut_out = wait(cut);
    let full_out = wait(full);
    wait(stack);
    let ticks = summary(&dir).summary.ticks;

    let (full_ticks, full_mission) = state_ticks(&full_path);
    let (cut_ticks, cut_mission) = state_ticks(&cut_path);
    assert!(full_mission && cut_mission, "both carry the mission");
    let full_err = String::from_utf8_lossy(&full_out.stderr);
    let cut_err = String::from_utf8_lossy(&cut_out.stderr);
    assert_contiguous("full", &full_ticks, &full_err);
    assert_contiguous("interrupted", &cut_ticks, &cut_err);
    assert!(full_ticks[0] > 0, "attached mid-run");
    assert_eq!(full_ticks.last(), Some(&ticks), "recorded to the run's end");
    assert!(
        *cut_ticks.last().unwrap() < ticks,
        "the interrupted one ended early"
    );
    assert!(full_err.contains("the run ended"), "{full_err}");
    assert!(cut_err.contains("stopped after"), "{cut_err}");
    // The run's logger was not disturbed: its recording is whole.
    let (run_ticks, _) = state_ticks(&dir.join("run.mcap"));
    assert_eq!(run_ticks, (0..=ticks).collect::<Vec<_>>());

    let plot = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("plot")
        .arg(&full_path)
        .arg("--out")
        .arg(dir.join("plots"))
        .output()
        .unwrap();
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    // Nothing of the run, nor of its recorders, is left in shared memory.
    assert!(shm_of(launch_pid).is_empty(), "{:?}", shm_of(launch_pid));
}

fn mcap_files(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn a_directory_without_run_json_is_an_input_error_and_nothing_is_written() {
    let dir = run_dir("no-run-json");
    std::fs::create_dir_all(&dir).unwrap();
    let out = record(&dir, &[]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&dir.display().to_string()), "{err}");
    assert!(err.contains("run.json"), "{err}");
    assert!(mcap_files(&dir).is_empty());
}

#[test]
fn a_run_that_is_not_running_is_an_input_error_and_nothing_is_written() {
    let dir = run_dir("not-running");
    std::fs::create_dir_all(&dir).unwrap();
    let info = RunInfo {
        prefix: "tdm0x0_".into(),
        root: dir.join("no-such-root"),
        mission: "cooperative".into(),
        config: common::config("cooperative").into(),
        overrides: vec![],
        namespace: None,
    };
    std::fs::write(
        dir.join(RunInfo::FILE),
        serde_json::to_string(&info).unwrap(),
    )
    .unwrap();
    let out = record(&dir, &[]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not running"), "{err}");
    assert!(mcap_files(&dir).is_empty());
}
