//! `tandem replay` on real runs: every process of a real-time run replays bit for bit, a
//! changed gain shows at the first tick its task acts, a restarted controller's two lives
//! both replay (and every process's in lockstep), and a killed logger's recording replays
//! up to its cut.

use std::collections::{BTreeSet, HashSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;
use tandem_recording::Recording;

use crate::common::{self, launch, realtime_slot};

fn run_dir(name: &str) -> PathBuf {
    common::run_dir("replay", name)
}

/// Runs `tandem launch cooperative` with `extra` to the end.
fn launched(dir: &Path, extra: &[&str]) {
    let out = launch("cooperative", dir, extra).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `tandem replay DIR --json extra...`: its exit code and report.
fn replay(dir: &Path, extra: &[&str]) -> (i32, Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("replay")
        .arg(dir)
        .arg("--json")
        .args(extra)
        .output()
        .unwrap();
    let report = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("{e}: {}", String::from_utf8_lossy(&out.stderr));
    });
    (out.status.code().unwrap(), report)
}

/// The report of `process`.
fn of<'a>(report: &'a Value, process: &str) -> &'a Value {
    report["processes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["process"] == process)
        .unwrap_or_else(|| panic!("no {process} in {report}"))
}

/// Launches a real-time run with `extra` until its replay `whole` says the recording has
/// what the test looks at (at most three launches), and returns that replay. A logger
/// starved by other load (a CPU hog of another suite) loses messages, which the replay
/// reports as a cut; such a recording cannot show a property of the replay after its cut.
fn realtime_run(dir: &Path, extra: &[&str], whole: impl Fn(&Value) -> bool) -> (i32, Value) {
    let mut args = vec!["--mode", "realtime"];
    args.extend(extra);
    let mut last = None;
    for attempt in 0..3 {
        let _ = std::fs::remove_dir_all(dir);
        {
            let _rt = realtime_slot();
            launched(dir, &args);
        }
        let (code, report) = replay(dir, &[]);
        if whole(&report) {
            return (code, report);
        }
        eprintln!("launch {attempt}: the recording lost messages, launching again: {report}");
        last = Some((code, report));
    }
    last.unwrap()
}

/// The recording's cut, if any (every process reports the same one).
fn cut_of(report: &Value) -> &Value {
    &of(report, "plant")["cut"]
}

const PROCESSES: [&str; 4] = [
    "plant",
    "controller.left",
    "controller.right",
    "coordinator",
];

/// The ticks each of [`PROCESSES`] sent outputs in, as recorded in the run at `dir`
/// (repeats across segments dropped): the plant's states; a controller's commands,
/// requests and statuses (the cooperative mission's controller i drives robot i); the
/// coordinator's velocities and phases.
fn output_ticks(dir: &Path) -> [BTreeSet<u64>; 4] {
    use tandem_messages::topics::TopicId;
    #[derive(serde::Deserialize)]
    struct Head {
        header: tandem_messages::Header,
        robot: Option<usize>,
        controller: Option<usize>,
    }
    let mut seen = HashSet::new();
    let mut out: [BTreeSet<u64>; 4] = Default::default();
    tandem_recording::read::for_each_message(dir, |_, channel, _, data| {
        let Some((topic, _)) = tandem_recording::topics::parse(channel) else {
            return Ok(());
        };
        use TopicId::{Command, Phase, Request, State, Status, Velocity};
        if !matches!(topic, State | Command | Request | Status | Velocity | Phase) {
            return Ok(());
        }
        let h: Head = serde_json::from_value(data.json(Some(topic))?)?;
        let process = match topic {
            Command | Request => h.robot.map(|r| 1 + r),
            Status => h.controller.map(|c| 1 + c),
            Velocity | Phase => Some(3),
            _ => Some(0),
        };
        if seen.insert((channel.to_string(), h.header.epoch, h.header.seq)) {
            if let Some(i) = process {
                out[i].insert(h.header.tick);
            }
        }
        Ok(())
    })
    .unwrap();
    out
}

#[test]
fn a_real_time_run_replays_identical_for_every_process() {
    let dir = run_dir("realtime");
    let (code, report) = realtime_run(&dir, &[], |r| cut_of(r).is_null());
    let recorded = output_ticks(&dir);
    let last = *recorded[0].last().unwrap();
    assert_eq!(code, 0, "{report:#}");
    // The ticks each process sent outputs in, as recorded: the plant's every state; each
    // controller's every tick it ran (it skips one whose state came while it was busy, more
    // on a loaded machine), the coordinator's every answer or phase.
    let expected = recorded.map(|t| t.len() as u64);
    for (p, expected) in PROCESSES.iter().zip(expected) {
        let r = of(&report, p);
        assert_eq!(r["identical"], true, "{r:#}");
        assert_eq!(r["lives"], 1);
        assert!(r["cut"].is_null(), "{r:#}");
        assert_eq!(
            r["ticks"].as_u64(),
            Some(expected),
            "{p}: every recorded tick compared"
        );
        assert!(expected > last / 2, "{p} ran {expected} of {last} ticks");
    }
    assert_eq!(expected[0], last + 1, "a state of every tick");
    // Replay held a window of ticks, not the recording: the ticks it waits for, keeps
    // for older inputs, and one batch (256).
    let held = &report["held"];
    let window = held["ahead"].as_u64().unwrap() + held["back"].as_u64().unwrap() + 256 + 2;
    let most = held["most_ticks"].as_u64().unwrap();
    assert!(most <= window && most < last / 10, "{held} of {last} ticks");
}

#[test]
fn a_changed_gain_is_reported_at_the_first_tick_its_task_acts() {
    let dir = run_dir("gain");
    {
        // A lockstep run takes every core it can: not while a real-time one runs.
        let _rt = realtime_slot();
        launched(&dir, &[]);
    }
    // The first tick at which goal1_left (in the grasping action only) has any activation
    // in the recorded statuses of the left controller.
    let rec = Recording::read(&dir).unwrap();
    let mission = rec.mission(&dir, None, &[]).unwrap();
    let task = mission
        .tasks
        .iter()
        .position(|t| t.name == "goal1_left")
        .unwrap() as u32;
    let acts = rec.statuses["left"]
        .iter()
        .map(|s| &s.msg)
        .find(|s| {
            s.tasks[..s.task_count as usize]
                .iter()
                .any(|t| t.task == task && t.activation > 0.0)
        })
        .unwrap()
        .header
        .tick;
    let grasping = mission
        .actions
        .iter()
        .position(|a| a.name == "grasping")
        .unwrap();
    let phase = &rec.phases.last().unwrap().msg;
    assert_eq!(
        acts, phase.action_start_ticks[grasping],
        "binary: from the action's first tick"
    );

    let (code, report) = replay(&dir, &["--process", "controller.left"]);
    assert_eq!(
        (code, &of(&report, "controller.left")["identical"]),
        (0, &Value::Bool(true))
    );
    let out = dir.join("whatif.mcap");
    let (code, report) = replay(
        &dir,
        &[
            "--process",
            "controller.left",
            "--set",
            "tasks.goal1_left.gain=0.5",
            "--record",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 1, "{report:#}");
    assert_eq!(report["processes"].as_array().unwrap().len(), 1);
    let d = &of(&report, "controller.left")["first_difference"];
    assert_eq!(d["tick"].as_u64(), Some(acts), "{d:#}");
    let topic = d["topic"].as_str().unwrap();
    assert!(
        topic == "/coop/request/left" || topic == "/command/left",
        "{d:#}"
    );
    assert_ne!(d["recorded"], d["replayed"]);

    // The what-if's recording is a run `tandem plot` reads: the left arm's replayed
    // commands differ from the recorded ones from that tick on, not before.
    let whatif = Recording::read(&out).unwrap();
    assert_eq!(whatif.states.len(), rec.states.len());
    let figures = dir.join("whatif-plots");
    let plot = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("plot")
        .arg(&out)
        .arg("--out")
        .arg(&figures)
        .output()
        .unwrap();
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let reqs = |r: &Recording| -> Vec<(u64, [f64; 6])> {
        r.requests["left"]
            .iter()
            .map(|s| (s.msg.header.tick, s.msg.xref))
            .collect()
    };
    let (a, b) = (reqs(&rec), reqs(&whatif));
    assert_eq!(a.len(), b.len());
    let first = a.iter().zip(&b).find(|(x, y)| x != y).unwrap().0 .0;
    assert_eq!(first, acts);
}

#[test]
fn a_restarted_controllers_two_lives_both_replay() {
    let dir = run_dir("restart");
    let (code, report) = realtime_run(&dir, &["--inject", "kill:controller.left@4.0"], |r| {
        cut_of(r).is_null()
    });
    assert_eq!(code, 0, "{report:#}");
    let left = of(&report, "controller.left");
    assert_eq!(left["lives"], 2, "{left:#}");
    for p in PROCESSES {
        assert_eq!(of(&report, p)["identical"], true, "{report:#}");
    }
    // Both lives were compared: the second one's ticks too, to the end of the run (or, if
    // the logger lost messages under load, to where the recording is cut).
    let rec = Recording::read(&dir).unwrap();
    let end = match left["cut"]["tick"].as_u64() {
        Some(cut) => cut,
        None => rec.states.last().unwrap().msg.header.tick,
    };
    let kill = 4_000; // 4 s at 1 kHz
    assert!(end > kill + 1_000, "{report:#}");
    assert!(
        left["last_tick"].as_u64().unwrap() + 50 >= end,
        "{report:#}"
    );
}

#[test]
fn lockstep_lives_of_every_process_replay_through_their_restarts() {
    let dir = run_dir("lockstep-restarts");
    {
        let _rt = realtime_slot();
        launched(
            &dir,
            &[
                "--inject",
                "kill:controller.right@3.0",
                "--inject",
                "kill:plant@6.0",
                "--inject",
                "kill:coordinator@9.0",
            ],
        );
    }
    let (code, report) = replay(&dir, &[]);
    assert_eq!(code, 0, "{report:#}");
    for (p, lives) in [
        ("plant", 2),
        ("controller.left", 1),
        ("controller.right", 2),
        ("coordinator", 2),
    ] {
        let r = of(&report, p);
        assert_eq!(
            (&r["identical"], r["lives"].as_u64()),
            (&Value::Bool(true), Some(lives)),
            "{r:#}"
        );
    }
}

#[test]
fn a_recording_cut_by_a_killed_logger_replays_up_to_the_cut() {
    let dir = run_dir("logger");
    // A killed logger's successor writes what it had not flushed: the segments are whole.
    let (code, report) = realtime_run(&dir, &["--inject", "kill:logger@6.0"], |r| {
        cut_of(r).is_null()
    });
    assert!(
        dir.join("run.1.mcap").is_file(),
        "the restarted logger's segment"
    );
    assert_eq!(code, 0, "{report:#}");
    assert!(cut_of(&report).is_null(), "nothing lost: {report:#}");
    // A damaged segment: the killed logger's file torn inside a chunk (at about 4.5 s, in
    // transport), as by a write that never finished. What it still holds replays, and the
    // replay stops at the tear.
    let torn = dir.join("run.mcap");
    let len = std::fs::metadata(&torn).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&torn)
        .unwrap()
        .set_len(len * 3 / 4)
        .unwrap();
    let (code, report) = replay(&dir, &[]);
    assert_eq!(code, 0, "identical up to the cut: {report:#}");
    let first_segment = Recording::read(&dir.join("run.mcap")).unwrap();
    let segment_end = first_segment.states.last().unwrap().msg.header.tick;
    let kill = 6.0 * 1000.0; // the real-time rate, 1 kHz
    let recorded = output_ticks(&dir);
    for (p, recorded) in PROCESSES.iter().zip(recorded) {
        let r = of(&report, p);
        assert_eq!(r["identical"], true, "{r:#}");
        let cut = &r["cut"];
        assert!(
            cut["segment"].as_str().unwrap().ends_with("run.mcap"),
            "{cut:#}"
        );
        let at = cut["tick"].as_u64().unwrap();
        assert!(
            at <= segment_end && (at as f64) < kill,
            "{cut:#} vs {segment_end}"
        );
        // Every tick before the cut is compared, none after: the last compared is the
        // process's last recorded output before the cut.
        let last = r["last_tick"].as_u64().unwrap();
        assert_eq!(
            Some(&last),
            recorded.range(..at).next_back(),
            "{p}: cut at {at}"
        );
    }
    let plant = of(&report, "plant")["ticks"].as_u64().unwrap();
    assert_eq!(plant, of(&report, "plant")["cut"]["tick"].as_u64().unwrap());
}

/// A recording made before the payloads were CDR (every channel JSON; see its README)
/// still replays, every process identical, and plots.
#[test]
fn a_recording_with_json_payloads_still_replays_and_plots() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/json-recording");
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary
        .channels
        .values()
        .all(|c| c.message_encoding == "json"));
    let (code, report) = replay(&dir, &[]);
    assert_eq!(code, 0, "{report}");
    for p in [
        "plant",
        "controller.left",
        "controller.right",
        "coordinator",
    ] {
        assert_eq!(of(&report, p)["identical"], true, "{report}");
        assert!(of(&report, p)["ticks"].as_u64().unwrap() >= 100, "{report}");
    }
    let rec = Recording::read(&dir).unwrap();
    assert!(rec.states.len() > 100 && rec.statuses.len() == 2);
    let out = run_dir("json-recording-plot");
    let status = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("plot")
        .arg(&dir)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    assert!(out.join("grasp_stress.svg").is_file() && out.join("joints_left.svg").is_file());
}
