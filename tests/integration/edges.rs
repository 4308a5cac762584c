//! Reliability at the edges, with real signals: the supervisor SIGKILLed mid-run stops its
//! run in order (every child notices at once, the logger finishes the file, nothing of the
//! run stays alive) and the next launch removes whatever the dead run left; a SIGKILLed
//! logger's segment reads whole with the standard reader.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use serde_json::Value;
use tandem_bus::{Bus, Run, COMMAND};
use tandem_messages::Role;
use tandem_runfiles::RunInfo;

use crate::common::{self, assert_ends_at_rest, launch, realtime_slot, shm_of};

fn run_dir(name: &str) -> PathBuf {
    common::run_dir("edges", name)
}

/// Pids of the processes of the run with iceoryx2 `prefix` (their `--run PREFIX`), zombies
/// excluded: a dead child waiting for its new parent to reap it runs nothing.
fn processes_of_run(prefix: &str) -> Vec<u32> {
    let Ok(proc) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    proc.filter_map(|e| e.ok())
        .filter_map(|e| e.file_name().to_string_lossy().parse::<u32>().ok())
        .filter(|pid| {
            let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            let args: Vec<&[u8]> = cmdline.split(|&b| b == 0).collect();
            let ours = args
                .windows(2)
                .any(|w| w[0] == b"--run" && w[1] == prefix.as_bytes());
            ours && !is_zombie(*pid)
        })
        .collect()
}

fn is_zombie(pid: u32) -> bool {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // "pid (comm) S ...": the state follows the last parenthesis.
    stat.rsplit_once(')')
        .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z'))
}

/// (topic, message) of a finished recording, read with the mcap crate's streaming reader;
/// any damaged record fails the test.
fn recorded(path: &Path) -> Vec<(String, Value)> {
    let bytes = std::fs::read(path).unwrap_or_default();
    let stream = mcap::MessageStream::new(&bytes)
        .unwrap_or_else(|e| panic!("{} is no MCAP file: {e}", path.display()));
    stream
        .map(|m| m.unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .map(|m| {
            let value = tandem_recording::encoding::json_of(&m).unwrap();
            (m.channel.topic.clone(), value)
        })
        .collect()
}

fn last_state_tick(messages: &[(String, Value)]) -> Option<u64> {
    messages
        .iter()
        .filter(|(t, _)| t == "/plant/state")
        .filter_map(|(_, v)| tandem_recording::header_of(v))
        .map(|h| h.tick)
        .max()
}

/// Waits until the run in `dir`, started as `sup`, has recorded a plant state past
/// `tick`; its run info.
fn wait_for_tick(sup: &mut std::process::Child, dir: &Path, tick: u64) -> RunInfo {
    loop {
        assert!(
            sup.try_wait().unwrap().is_none(),
            "the launch ended before tick {tick}"
        );
        if let Ok(info) = RunInfo::read(dir) {
            if common::last_recorded_tick(&dir.join("run.mcap")).is_some_and(|k| k >= tick) {
                return info;
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_killed_supervisors_run_stops_in_order_and_the_next_launch_removes_its_files() {
    let _rt = realtime_slot();
    let dir = run_dir("orphaned");
    let mut sup = launch("cooperative", &dir, &["--mode", "realtime"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let first = sup.id();
    // Mid-run: during the grasp, 2 s in.
    let info = wait_for_tick(&mut sup, &dir, 2000);
    let children = processes_of_run(&info.prefix);
    assert_eq!(
        children.len(),
        5,
        "logger, coordinator, 2 controllers, plant"
    );
    let recorded_at_kill = common::last_recorded_tick(&dir.join("run.mcap")).unwrap();

    sup.kill().unwrap(); // SIGKILL
    sup.wait().unwrap();
    let killed = Instant::now();
    // The bound: no process of the run alive 3 s after the supervisor's death.
    while !processes_of_run(&info.prefix).is_empty() && killed.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let left = processes_of_run(&info.prefix);
    assert!(left.is_empty(), "still running 3 s later: {left:?}");
    eprintln!(
        "every child of the run gone {:?} after the supervisor's SIGKILL; {} files of it in /dev/shm",
        killed.elapsed(),
        shm_of(first).len()
    );

    // The logger recorded on to the plant's shutdown and finished the file.
    let rec = recorded(&dir.join("run.mcap"));
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    assert!(mcap::Summary::read(&bytes).unwrap().is_some(), "finished");
    assert!(last_state_tick(&rec).unwrap() >= recorded_at_kill);
    let plant_ended = rec.iter().any(|(t, v)| {
        t == "/events"
            && v["name"] == "plant"
            && v["message"]
                .as_str()
                .is_some_and(|m| m.contains("finished"))
    });
    assert!(
        plant_ended,
        "the plant's shutdown event is in the recording"
    );
    // And the robots were brought to rest before it.
    assert_ends_at_rest(&dir.join("run.mcap"));

    // The next launch cleans up what the dead run left, and leaves nothing itself.
    let dir2 = run_dir("after-orphaned");
    let next = launch("cooperative", &dir2, &["--no-record"])
        .spawn()
        .unwrap();
    let second = next.id();
    let out = next.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(shm_of(first).is_empty(), "left {:?}", shm_of(first));
    assert!(shm_of(second).is_empty(), "left {:?}", shm_of(second));
    assert!(
        !info.root.exists(),
        "{} is still there",
        info.root.display()
    );
}

#[test]
fn a_killed_loggers_segment_reads_whole_with_the_standard_reader() {
    let dir = run_dir("killed-logger");
    let out = launch(
        "cooperative",
        &dir,
        &[
            "--inject",
            "kill:logger@4.0",
            "--set",
            "mission.max_time_s=6",
        ],
    )
    .output()
    .unwrap();
    // Cut short at 6 s: the mission does not complete; the launch still ends in order.
    let summary = common::summary(&dir);
    assert!(
        !summary.summary.completed,
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Strict: every record of the killed segment reads, up to its footer.
    let first = recorded(&dir.join("run.mcap"));
    let second = recorded(&dir.join("run.1.mcap"));
    let ticks: Vec<u64> = first
        .iter()
        .filter(|(t, _)| t == "/plant/state")
        .filter_map(|(_, v)| tandem_recording::header_of(v))
        .map(|h| h.tick)
        .collect();
    // The lockstep plant waits for its logger: the segment holds every tick up to its
    // last flush.
    let last = *ticks.last().expect("states before the kill");
    assert_eq!(ticks, (0..=last).collect::<Vec<_>>());
    assert!(
        last_state_tick(&second).unwrap() > last,
        "the new segment goes on"
    );
}

/// Every segment of the recording in `dir` (`run.mcap`, `run.1.mcap`, ...), in order.
fn segments(dir: &Path) -> Vec<PathBuf> {
    std::iter::once(dir.join("run.mcap"))
        .chain((1..).map(|n| dir.join(format!("run.{n}.mcap"))))
        .take_while(|p| p.exists())
        .collect()
}

/// A logger killed, stopped briefly and stopped past its hang limit loses nothing: the
/// segments together hold every plant state once, and no message twice.
fn a_logger_fault_loses_no_recorded_tick(mode: &str) {
    let dir = run_dir(&format!("logger-faults-{mode}"));
    let out = launch(
        "cooperative",
        &dir,
        &[
            "--mode",
            mode,
            "--inject",
            "kill:logger@3.0",
            "--inject",
            "stop:logger@6.0+0.15",
            "--inject",
            "stop:logger@9.0+0.6",
        ],
    )
    .output()
    .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let summary = common::summary(&dir);
    assert!(summary.summary.completed, "{stderr}");
    let files = segments(&dir);
    assert!(
        files.len() >= 3,
        "a kill and a hang: three segments at least; {files:?}"
    );
    let mut ticks = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for file in &files {
        let bytes = std::fs::read(file).unwrap();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let key = (m.channel.topic.clone(), m.publish_time);
            assert!(
                seen.insert(key),
                "{} recorded twice: {file:?}",
                m.channel.topic
            );
            if m.channel.topic == "/plant/state" {
                let v: Value = tandem_recording::encoding::json_of(&m).unwrap();
                ticks.push(tandem_recording::header_of(&v).unwrap().tick);
            }
        }
    }
    ticks.sort_unstable();
    // Ticks 0..=K and the final rest state K+1.
    let expected: Vec<u64> = (0..=summary.summary.ticks).collect();
    let missing: Vec<u64> = expected
        .iter()
        .filter(|k| ticks.binary_search(k).is_err())
        .copied()
        .collect();
    assert!(
        missing.is_empty(),
        "{} ticks lost: {missing:?}",
        missing.len()
    );
    assert_eq!(ticks, expected);
    assert_ends_at_rest(files.last().unwrap());
}

#[test]
fn a_logger_fault_in_lockstep_loses_no_recorded_tick() {
    a_logger_fault_loses_no_recorded_tick("lockstep");
}

#[test]
fn a_logger_fault_in_real_time_loses_no_recorded_tick() {
    let _rt = realtime_slot();
    a_logger_fault_loses_no_recorded_tick("realtime");
}

/// A same-user client that joined the run (`tandem join`) publishes robot 0's commands during transport, as
/// the adversary did: stamped with the real controller's tick, seq and epoch,
/// 0.8 rad/s on every joint, every millisecond for 2 s. Not a velocity of it reaches the
/// robot: the mission completes on time with the grasp stress of a quiet run.
#[test]
fn a_foreign_publisher_moves_nothing_and_is_reported() {
    let _rt = realtime_slot();
    let dir = run_dir("foreign");
    let mut sup = launch("cooperative", &dir, &["--mode", "realtime"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Grasped at 3.38 s: intrude from 4 s on.
    let info = wait_for_tick(&mut sup, &dir, 4000);
    // Into the run's own /dev/shm, as `tandem join` puts a client (docs/ABI.md): the
    // publisher is then on the run's services, and the admission check is what stops it.
    if let Some(ns) = info.namespace {
        ns.join_this_thread().unwrap();
    }
    let bus = Bus::join(
        &Run::new(info.prefix.as_str(), info.root.as_path()),
        &Role::observer("intruder"),
    )
    .unwrap();
    let real = bus.inbox(&COMMAND).unwrap();
    let mut fake = bus.outbox(&COMMAND, &[Role::Plant]).unwrap();
    let until = Instant::now() + Duration::from_secs(2);
    let mut sent = 0;
    while Instant::now() < until {
        let mut newest = None;
        real.drain(|c| {
            if c.robot == 0 {
                newest = Some(*c);
            }
        })
        .unwrap();
        if let Some(mut c) = newest {
            c.qdot = [0.8; 7];
            fake.send(c).unwrap();
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    drop((fake, real, bus));
    assert!(sent > 500, "{sent} foreign commands sent");
    let status = sup.wait().unwrap();
    assert!(status.success());

    let s = common::summary(&dir);
    assert!(s.summary.completed);
    // A quiet run: 12,747 ticks and 0.014 mm; the attack that worked: 1.7 s late, 11.7 mm.
    // Ticks the plant held every arm (a loaded machine's late commands) delay the end too.
    let held = common::held_per_arm(&s)
        .iter()
        .map(|(_, t)| *t)
        .max()
        .unwrap_or(0);
    assert!(
        s.summary.ticks < 13_100 + held,
        "{} ticks, {held} held",
        s.summary.ticks
    );
    let stress = s.summary.grasp_stress.unwrap().max_position_m;
    assert!(stress < 1e-4, "grasp stress {stress} m");
    // The plant said whose samples it dropped, once.
    let me = std::process::id();
    let reports: Vec<String> = recorded(&dir.join("run.mcap"))
        .into_iter()
        .filter(|(t, v)| t == "/events" && v["name"] == "plant")
        .filter_map(|(_, v)| v["message"].as_str().map(String::from))
        .filter(|m| m.contains("not a process of this run"))
        .collect();
    assert_eq!(reports.len(), 1, "{reports:?}");
    assert!(
        reports[0].contains(&format!("tandem/command from pid {me}")),
        "{reports:?}"
    );
}
