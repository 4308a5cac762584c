//! The multi-process stack, measured: lockstep throughput against `tandem sim` in the same
//! run, the one-hop latency of the transport as used here, and a real-time run.
//!
//! `cargo bench --bench stack` (add `-- --realtime` for the 60 s real-time run;
//! `-- --cooperation` for the real-time cooperation table of docs/BENCHMARKS.md: 5 runs
//! fault-free, 5 under a CPU hog on every core, against lockstep's grasp stress).

use std::process::Command;
use std::time::{Duration, Instant};

use tandem_bus::{now_ns, Bus, Run, PLANT_STATE};
use tandem_messages::{PlantState, Role};

fn tandem(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .output()
        .expect("tandem runs");
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn config(name: &str) -> String {
    format!("{}/configs/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

fn summary(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Ticks/s of `tandem sim` (whole process, as a user runs it) and of `tandem launch`.
fn throughput(name: &str, runs: usize) {
    let dir = std::env::temp_dir().join(format!("tandem-bench-{}", std::process::id()));
    let mut sim = Vec::new();
    let mut stack = Vec::new();
    let mut recorded = Vec::new();
    let mut ticks = 0;
    for _ in 0..runs {
        let t = Instant::now();
        tandem(&["sim", &config(name)]);
        let sim_s = t.elapsed().as_secs_f64();
        let _ = std::fs::remove_dir_all(&dir);
        tandem(&[
            "launch",
            &config(name),
            "--no-record",
            "--run-dir",
            dir.to_str().unwrap(),
        ]);
        let s = summary(&dir);
        ticks = s["ticks"].as_u64().unwrap();
        stack.push(s["timing"]["ticks_per_s"].as_f64().unwrap());
        sim.push(ticks as f64 / sim_s);
        let _ = std::fs::remove_dir_all(&dir);
        tandem(&["launch", &config(name), "--run-dir", dir.to_str().unwrap()]);
        recorded.push(summary(&dir)["timing"]["ticks_per_s"].as_f64().unwrap());
    }
    let (sim, stack, rec) = (
        percentile(&mut sim, 0.5),
        percentile(&mut stack, 0.5),
        percentile(&mut recorded, 0.5),
    );
    println!(
        "lockstep {name}: {ticks} ticks; tandem sim {sim:.0} ticks/s; launch {stack:.0} ticks/s (ratio {:.2}); launch recording {rec:.0} ticks/s; median of {runs}",
        stack / sim
    );
    let s = summary(&dir);
    for p in s["processes"].as_array().unwrap() {
        println!(
            "  peak RSS {:<18} {:>6} KiB",
            p["name"].as_str().unwrap(),
            p["peak_rss_kib"]
        );
    }
    let size = std::fs::metadata(dir.join("run.mcap")).map_or(0, |m| m.len());
    println!(
        "  recording {} bytes for {} ticks ({:.1} s simulated)",
        size, ticks, s["sim_time_s"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// One hop as the stack uses it: publish + notify, the receiver wakes on its event and
/// takes the sample. And the same with the receiver spinning on `receive()`.
fn one_hop(samples: usize) {
    let run = Run::new(
        Run::fresh_prefix(),
        std::env::temp_dir()
            .join("tandem")
            .join(format!("bench{}", std::process::id())),
    );
    for busy in [false, true] {
        let (tx, rx) = std::sync::mpsc::channel::<Vec<f64>>();
        let ready = std::sync::Arc::new(std::sync::Barrier::new(2));
        let (r2, run2) = (ready.clone(), run.clone());
        let receiver = std::thread::spawn(move || {
            let bus = Bus::join(&run2, &Role::observer("receiver")).unwrap();
            let inbox = bus.inbox(&PLANT_STATE).unwrap();
            let wake = bus.wake().unwrap();
            r2.wait();
            let mut lat = Vec::with_capacity(samples);
            while lat.len() < samples {
                if !busy {
                    wake.wait(Duration::from_millis(100)).unwrap();
                }
                inbox
                    .drain(|s| {
                        lat.push((now_ns() - s.header.stamp_ns) as f64 / 1e3);
                    })
                    .unwrap();
            }
            tx.send(lat).unwrap();
        });
        let bus = Bus::join(&run, &Role::observer("sender")).unwrap();
        let mut out = bus
            .outbox(&PLANT_STATE, &[Role::observer("receiver")])
            .unwrap();
        ready.wait();
        std::thread::sleep(Duration::from_millis(50));
        for _ in 0..samples {
            out.send(PlantState::default()).unwrap();
            std::thread::sleep(Duration::from_micros(200));
        }
        let mut lat = rx.recv().unwrap();
        receiver.join().unwrap();
        println!(
            "one hop, receiver {}: p50 {:.1} us, p99 {:.1} us ({samples} samples, PlantState {} bytes)",
            if busy { "busy-polling" } else { "waiting on its event" },
            percentile(&mut lat, 0.5),
            percentile(&mut lat, 0.99),
            std::mem::size_of::<PlantState>()
        );
    }
    let _ = run.remove_files();
}

fn realtime() {
    let dir = std::env::temp_dir().join(format!("tandem-bench-rt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // The UVMS mission at 1 kHz with a slower alignment: a little over a minute.
    tandem(&[
        "launch",
        &config("uvms_nodule"),
        "--mode",
        "realtime",
        "--set",
        "mission.rate_hz=1000",
        "--set",
        "tasks.alignment.gain=0.12",
        "--run-dir",
        dir.to_str().unwrap(),
    ]);
    let s = summary(&dir);
    println!(
        "realtime uvms_nodule at 1 kHz: {} ticks ({:.1} s)",
        s["ticks"], s["sim_time_s"]
    );
    println!("  {}", serde_json::to_string(&s["timing"]).unwrap());
    let size = std::fs::metadata(dir.join("run.mcap")).map_or(0, |m| m.len());
    println!("  recording {size} bytes");
    for p in s["processes"].as_array().unwrap() {
        println!(
            "  peak RSS {:<18} {:>6} KiB",
            p["name"].as_str().unwrap(),
            p["peak_rss_kib"]
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    let dir = std::env::temp_dir().join(format!("tandem-bench-rtc-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    tandem(&[
        "launch",
        &config("cooperative"),
        "--mode",
        "realtime",
        "--run-dir",
        dir.to_str().unwrap(),
    ]);
    let s = summary(&dir);
    println!(
        "realtime cooperative at 1 kHz: {} ticks, completed {}",
        s["ticks"], s["completed"]
    );
    println!("  {}", serde_json::to_string(&s["timing"]).unwrap());
    println!("  grasp stress {}", s["grasp_stress"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// One busy process per core at the default priority, until dropped.
struct Hog(Vec<std::process::Child>);

impl Hog {
    fn start() -> Self {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        Self(
            (0..cores)
                .map(|_| {
                    Command::new("sh")
                        .args(["-c", "while :; do :; done"])
                        .spawn()
                        .expect("sh runs")
                })
                .collect(),
        )
    }
}

impl Drop for Hog {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Grasp stress (mm) of a launch of `cooperative` with `extra` arguments; its summary.
fn cooperative_launch(dir: &std::path::Path, extra: &[&str]) -> (f64, serde_json::Value) {
    let _ = std::fs::remove_dir_all(dir);
    let file = config("cooperative");
    let mut args = vec!["launch", file.as_str()];
    args.extend_from_slice(&["--no-record", "--run-dir", dir.to_str().unwrap()]);
    args.extend_from_slice(extra);
    tandem(&args);
    let s = summary(dir);
    let stress = s["grasp_stress"]["max_position_m"].as_f64().unwrap() * 1e3;
    (stress, s)
}

/// The real-time cooperation table: per run, stress, its ratio to lockstep's, misses,
/// and per arm latency p50/p99/max and held ticks.
fn cooperation(runs: usize) {
    let dir = std::env::temp_dir().join(format!("tandem-bench-coop-{}", std::process::id()));
    let (lockstep, _) = cooperative_launch(&dir, &[]);
    println!("lockstep cooperative: grasp stress {lockstep:.4} mm");
    println!("| load | run | completed | stress (mm) | / lockstep | misses | left p50/p99/max (us) | right p50/p99/max (us) | held ticks |");
    for load in ["none", "hog"] {
        let hog = (load == "hog").then(Hog::start);
        for run in 1..=runs {
            let (stress, s) = cooperative_launch(&dir, &["--mode", "realtime"]);
            let t = &s["timing"];
            let arm = |r: usize| {
                let l = &t["latency_us"][r];
                format!(
                    "{:.0} / {:.0} / {:.0}",
                    l["p50"].as_f64().unwrap(),
                    l["p99"].as_f64().unwrap(),
                    l["max"].as_f64().unwrap()
                )
            };
            println!(
                "| {load} | {run} | {} | {stress:.4} | {:.2} | {} of {} | {} | {} | {} |",
                s["completed"],
                stress / lockstep,
                t["deadline_misses"],
                s["ticks"],
                arm(0),
                arm(1),
                t["latency_us"][0]["held_ticks"],
            );
            if run == runs {
                for (r, l) in t["latency_us"].as_array().unwrap().iter().enumerate() {
                    println!("  arm {r} stages of the last run: {}", l["stages_us"]);
                }
            }
        }
        drop(hog);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--list") {
        return; // cargo bench -- --list
    }
    if args.iter().any(|a| a == "--cooperation") {
        cooperation(5);
        return;
    }
    one_hop(5000);
    throughput("cooperative", 5);
    throughput("uvms_nodule", 3);
    if args.iter().any(|a| a == "--realtime") {
        realtime();
    }
}
