//! `tandem replay`, measured: how much faster than real time a recorded run replays. One
//! real-time launch of `cooperative` (1 kHz, about 13 s, recorded) and one lockstep one,
//! then the whole command (every process, and each alone) five times each; wall time and
//! CPU time (user + system, all threads) of the replay, against the run's duration.
//!
//! `cargo bench --bench replay`

use std::path::Path;
use std::process::Command;
use std::time::Instant;

fn tandem(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .output()
        .expect("tandem runs");
    out
}

fn config(name: &str) -> String {
    format!("{}/configs/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

/// CPU time (s) used by finished children so far.
fn children_cpu_s() -> f64 {
    // SAFETY: getrusage writes into the zeroed struct we own; RUSAGE_CHILDREN is valid.
    let ru = unsafe {
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru);
        ru
    };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The run's mission (simulated) time and wall time (s), from its summary.
fn run_seconds(dir: &Path) -> (f64, f64) {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("summary");
    (
        v["sim_time_s"].as_f64().expect("sim_time_s"),
        v["timing"]["wall_s"].as_f64().expect("timing.wall_s"),
    )
}

/// Medians of `runs` replays of `dir` (`extra` arguments): the command's wall and CPU
/// seconds, and the wall seconds of its two parts (reading the recording, replaying).
struct Measured {
    wall: f64,
    cpu: f64,
    read: f64,
    replay: f64,
}

fn replay(dir: &Path, extra: &[&str], runs: usize) -> Measured {
    let (mut wall, mut cpu, mut read, mut rep) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..runs {
        let c0 = children_cpu_s();
        let t0 = Instant::now();
        let mut args = vec!["replay", dir.to_str().unwrap(), "--json"];
        args.extend(extra);
        let out = tandem(&args);
        wall.push(t0.elapsed().as_secs_f64());
        cpu.push(children_cpu_s() - c0);
        let report = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(0), "{report}");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the report");
        read.push(v["timing"]["read_s"].as_f64().expect("read_s"));
        rep.push(v["timing"]["replay_s"].as_f64().expect("replay_s"));
    }
    Measured {
        wall: median(&mut wall),
        cpu: median(&mut cpu),
        read: median(&mut read),
        replay: median(&mut rep),
    }
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return; // `cargo test --benches` asks for the list
    }
    let base = std::env::temp_dir().join(format!("tandem-bench-replay-{}", std::process::id()));
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("cores: {cores}; five replays each, medians");
    println!(
        "| run | process | mission time | run wall | replay wall | x mission time | replay CPU | of it: read / replay |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for mode in ["realtime", "lockstep"] {
        let dir = base.join(mode);
        let _ = std::fs::remove_dir_all(&dir);
        let out = tandem(&[
            "launch",
            &config("cooperative"),
            "--mode",
            mode,
            "--run-dir",
            dir.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let (mission_s, wall_s) = run_seconds(&dir);
        for process in ["all", "plant", "controller.left", "coordinator"] {
            let extra: Vec<&str> = match process {
                "all" => vec![],
                p => vec!["--process", p],
            };
            let m = replay(&dir, &extra, 5);
            println!(
                "| `cooperative` {mode} | {process} | {mission_s:.2} s | {wall_s:.2} s | {:.2} s | {:.1}x | {:.2} s | {:.2} / {:.2} s |",
                m.wall,
                mission_s / m.wall,
                m.cpu,
                m.read,
                m.replay
            );
        }
    }
    let _ = std::fs::remove_dir_all(&base);
}
