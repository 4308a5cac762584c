//! Property tests over every input a user or a file gives (proptest): mission configs and
//! `--set` values (mutations of every shipped config), deployment files, `--inject` specs,
//! `tandem solve` stacks and damaged recordings. Each case must end in a value or an error,
//! never a panic or an abort. A mission that loads is also built into its processes and,
//! cut short, run.
//!
//! `.ci/run` runs a bounded number of cases of each; `TANDEM_FUZZ_CASES=100000` runs more
//! (docs/RELIABILITY.md, "Bad input").

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError};
use tandem::sim::Simulation;
use tandem_messages::topics::TopicId;
use tandem_messages::Role;
use tandem_missions::{Clock, Mission};
use tandem_supervisor::inject::Fault;

use crate::common::config;

const SHIPPED: [&str; 4] = [
    "cooperative",
    "cooperative_course",
    "bimanual",
    "uvms_nodule",
];

/// `ci` cases, or `TANDEM_FUZZ_CASES`; no regression files written into the tree.
fn cases(ci: u32) -> Config {
    let n = std::env::var("TANDEM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(ci);
    Config {
        cases: n,
        failure_persistence: None,
        ..Config::default()
    }
}

fn text(name: &str) -> String {
    std::fs::read_to_string(config(name)).unwrap()
}

/// Every key of a config as `--set` addresses it: tables by key, arrays of tables by each
/// element's `name`, any other value whole.
fn keys(value: &toml::Value, path: &str, out: &mut Vec<String>) {
    let join = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                keys(v, &join(k), out);
            }
        }
        toml::Value::Array(a) if a.iter().all(toml::Value::is_table) && !a.is_empty() => {
            for (i, e) in a.iter().enumerate() {
                let name = e.get("name").and_then(toml::Value::as_str);
                keys(e, &join(&name.map_or(i.to_string(), str::to_string)), out);
            }
        }
        _ => out.push(path.to_string()),
    }
}

/// The `--set` keys of every shipped config, by config, computed once.
fn shipped_keys() -> &'static Vec<(String, Vec<String>)> {
    static KEYS: OnceLock<Vec<(String, Vec<String>)>> = OnceLock::new();
    KEYS.get_or_init(|| {
        SHIPPED
            .iter()
            .map(|name| {
                let value: toml::Value = toml::from_str(&text(name)).unwrap();
                let mut out = Vec::new();
                keys(&value, "", &mut out);
                // Keys the compiler knows but a config may leave out.
                out.extend(
                    [
                        "mission.rate_hz",
                        "mission.transition_s",
                        "faults.stale_ticks",
                        "faults.coop_wait_ticks",
                        "faults.lockstep_watchdog_s",
                        "faults.max_restarts",
                        "faults.restart_window_s",
                        "faults.backoff_initial_s",
                        "faults.backoff_max_s",
                        "faults.hang_timeout_s",
                        "faults.plant_host_timeout_s",
                        "coordination.mu0",
                    ]
                    .map(String::from),
                );
                (name.to_string(), out)
            })
            .collect()
    })
}

/// A number as TOML writes it, including the edges of f64.
fn float() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|x| format!("{x:?}")),
        prop::sample::select(vec![
            "0.0", "-0.0", "-1.0", "1e-300", "1e300", "1e9", "1e30", "nan", "inf", "-inf", "0.001",
            "100000.0", "1e-7",
        ])
        .prop_map(String::from),
        (-1000.0..1000.0f64).prop_map(|x| format!("{x:?}")),
    ]
}

/// A `--set` value: numbers, integers at their edges, strings, booleans and arrays.
fn value() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        4 => float(),
        2 => prop::sample::select(vec![
            "0", "-1", "1", "2", "7", "9223372036854775807", "-9223372036854775808",
            "4294967296", "1000001",
        ])
        .prop_map(String::from),
        1 => "[a-z_.]{0,12}".prop_map(|s| format!("\"{s}\"")),
        1 => any::<bool>().prop_map(|b| b.to_string()),
    ];
    prop_oneof![
        4 => leaf.clone(),
        1 => prop::collection::vec(leaf, 0..9).prop_map(|v| format!("[{}]", v.join(", "))),
    ]
}

/// Loads `text` with `overrides` for both clocks; a mission that loads is built into its
/// processes and run for a few ticks.
fn load_and_run(text: &str, overrides: &[String]) -> Result<(), TestCaseError> {
    let _ = Mission::parse_as(text, "fuzz.toml", overrides, Clock::Realtime);
    let Ok(mission) = Mission::parse(text, "fuzz.toml", overrides) else {
        return Ok(());
    };
    // A few ticks: every process starts, steps and ends.
    let short = (4.0 * mission.dt).min(mission.max_time_s);
    let mut overrides = overrides.to_vec();
    overrides.push(format!("mission.max_time_s={short:?}"));
    if let Ok(mission) = Mission::parse(text, "fuzz.toml", &overrides) {
        if let Ok(mut sim) = Simulation::new(mission) {
            let _ = sim.run(|_| {});
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(cases(48))]

    #[test]
    fn no_set_value_of_any_shipped_config_panics(
        config in 0..SHIPPED.len(),
        sets in prop::collection::vec((any::<prop::sample::Index>(), value()), 1..4),
    ) {
        let (name, keys) = &shipped_keys()[config];
        let overrides: Vec<String> = sets
            .iter()
            .map(|(i, v)| format!("{}={v}", i.get(keys)))
            .collect();
        load_and_run(&text(name), &overrides)?;
    }

    #[test]
    fn no_edit_of_a_shipped_config_text_panics(
        config in 0..SHIPPED.len(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0..3u8, "[ -~\n]{0,3}"), 1..6),
    ) {
        let mut text = text(SHIPPED[config]).into_bytes();
        for (at, how, with) in &edits {
            let i = at.index(text.len() + 1);
            match how {
                0 => drop(text.splice(i..(i + with.len()).min(text.len()), with.bytes())),
                1 => drop(text.splice(i..i, with.bytes())),
                _ => drop(text.drain(i..(i + 4).min(text.len()))),
            }
        }
        let text = String::from_utf8_lossy(&text);
        let _ = Mission::parse(&text, "fuzz.toml", &[]);
        let _ = Mission::parse_as(&text, "fuzz.toml", &[], Clock::Realtime);
    }

    #[test]
    fn no_deployment_file_panics(
        edits in prop::collection::vec((any::<prop::sample::Index>(), "[ -~\n]{0,4}"), 0..6),
        port in prop_oneof![Just("0".to_string()), Just("65536".to_string()), "[0-9]{1,6}"],
    ) {
        let path = format!("{}/configs/deploy/two_hosts.toml", env!("CARGO_MANIFEST_DIR"));
        let mut text = std::fs::read_to_string(path).unwrap().replace("7448", &port);
        for (at, with) in &edits {
            let i = at.index(text.len() + 1);
            let i = (0..=i).rev().find(|&j| text.is_char_boundary(j)).unwrap_or(0);
            text.insert_str(i, with);
        }
        let processes = processes();
        if let Ok(d) = tandem_deploy::Deploy::parse(&text, "fuzz.toml") {
            let _ = d.check(&processes);
        }
    }

    #[test]
    fn no_inject_spec_panics(
        spec in "(kill|stop|crashloop|boom)?:?(plant|logger|coordinator|controller\\.left|x)?@?(-?[0-9]{0,25}(\\.[0-9]{0,3})?(e-?[0-9]{1,3})?|NaN|inf)?(\\+(-?[0-9]{0,25}(e[0-9]{1,3})?|NaN|inf))?",
    ) {
        let _ = Fault::parse(&spec, &processes(), 12.75);
    }

    #[test]
    fn no_stack_file_panics(
        dof in prop_oneof![40 => 0..12usize, 1 => Just(256usize), 1 => Just(257usize), 1 => Just(usize::MAX)],
        levels in prop::collection::vec((0..5usize, 0..14usize, any::<u8>()), 0..5),
        numbers in prop::collection::vec(float(), 1..64),
    ) {
        let number = |k: usize| {
            let n = &numbers[k % numbers.len()];
            // JSON has no NaN nor infinities: their nearest words are errors too.
            n.replace("nan", "NaN").replace("inf", "1e999")
        };
        let mut k = 0;
        let mut row = |len: usize| {
            let v: Vec<String> = (0..len).map(|_| { k += 1; number(k) }).collect();
            format!("[{}]", v.join(","))
        };
        let text_levels: Vec<String> = levels
            .iter()
            .map(|&(rows, cols, _)| {
                let jacobian: Vec<String> = (0..rows).map(|_| row(cols)).collect();
                format!(
                    "{{\"activation\":{},\"jacobian\":[{}],\"reference\":{}}}",
                    row(rows),
                    jacobian.join(","),
                    row(rows)
                )
            })
            .collect();
        let text = format!("{{\"dof\":{dof},\"levels\":[{}]}}", text_levels.join(","));
        if let Ok((dof, levels, params)) = tandem::stack_file::parse(&text, "fuzz.json") {
            let mut stack = tandem_tpik::Stack::with_dim(nalgebra::Dyn(dof), params);
            for l in &levels {
                stack.apply(&l.activation, &l.jacobian, &l.reference);
            }
            let _ = stack.finish();
        }
    }
}

fn processes() -> Vec<Role> {
    let mission = Mission::load(config("cooperative"), &[]).unwrap();
    tandem_runtime::Topology::of(&mission).start_order(true)
}

/// A short recording of `tandem sim` (cooperative, 0.1 s), made once.
fn recording() -> &'static (PathBuf, Vec<u8>) {
    static REC: OnceLock<(PathBuf, Vec<u8>)> = OnceLock::new();
    REC.get_or_init(|| {
        let dir = crate::common::run_dir("fuzz", "recording");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let overrides = ["mission.max_time_s=0.1".to_string()];
        let mission = Mission::load(config("cooperative"), &overrides).unwrap();
        let mut rec = tandem_recording::Recorder::create(&path, &mission).unwrap();
        rec.config(Path::new(&config("cooperative")), &overrides)
            .unwrap();
        let mut sim = Simulation::new(mission).unwrap();
        sim.run_messages(|m| rec.record(m).unwrap()).unwrap();
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        (dir, bytes)
    })
}

/// Reads a damaged recording as `tandem plot`, `tandem replay` and a resuming logger or
/// `tandem record` do; replays it where it still names its mission.
fn read_damaged(path: &Path) {
    let _ = tandem_recording::Recording::read(path);
    let _ = tandem_recording::resume::Recorded::read(&[path.to_path_buf()]);
    let Ok(Some(source)) = tandem_recording::read::stored_mission(path) else {
        return;
    };
    let Ok(mission) = source.mission(&[]) else {
        return;
    };
    let Ok(survey) = tandem_replay::survey(path, &mission) else {
        return;
    };
    let processes = tandem_replay::processes(&mission);
    let outputs = tandem_replay::Outputs::Compared;
    let _ = tandem_replay::replay(path, &survey, &mission, &processes, outputs);
}

proptest! {
    #![proptest_config(cases(24))]

    #[test]
    fn no_damaged_recording_panics_a_reader(
        flips in prop::collection::vec((any::<prop::sample::Index>(), 0..8u8), 0..24),
        cut in prop::option::of(any::<prop::sample::Index>()),
        smear in prop::option::of((any::<prop::sample::Index>(), prop::collection::vec(any::<u8>(), 1..256))),
        case in any::<u64>(),
    ) {
        let (dir, bytes) = recording();
        let mut bytes = bytes.clone();
        for (at, bit) in &flips {
            let i = at.index(bytes.len());
            bytes[i] ^= 1 << bit;
        }
        if let Some((at, with)) = &smear {
            let i = at.index(bytes.len());
            let end = (i + with.len()).min(bytes.len());
            bytes[i..end].copy_from_slice(&with[..end - i]);
        }
        if let Some(at) = cut {
            bytes.truncate(at.index(bytes.len()));
        }
        let path = dir.join(format!("damaged-{case}.mcap"));
        std::fs::write(&path, &bytes).unwrap();
        read_damaged(&path);
        std::fs::remove_file(&path).unwrap();
    }
}

/// Overwrites 8 bytes of a message's payload, at an 8-byte boundary (a float or an
/// integer field, or two smaller ones), with `with`.
struct Corrupt<'a> {
    msg: &'a mut tandem_runtime::Owned,
    at: usize,
    with: [u8; 8],
}

impl tandem_messages::topics::Visit for Corrupt<'_> {
    type Out = ();
    fn visit<T: tandem_messages::Payload>(self, topic: tandem_messages::topics::Topic<T>) {
        let Some(mut value) = self.msg.payload(topic).copied() else {
            return;
        };
        let size = std::mem::size_of::<T>();
        let at = (self.at % size) & !7;
        let n = 8.min(size - at);
        // SAFETY: every payload is `#[repr(C)]` and made of integers and floats only
        // (docs/ABI.md), so any bytes at any offset inside it are a value of it.
        unsafe {
            let bytes = (&mut value as *mut T).cast::<u8>().add(at);
            std::ptr::copy_nonoverlapping(self.with.as_ptr(), bytes, n);
        }
        *self.msg = tandem_runtime::Owned::of(topic.msg(&value));
    }
}

/// What a broken process of the run puts in a field: the edges of floats and integers,
/// or noise.
fn garbage(rng: &mut impl rand::Rng) -> [u8; 8] {
    let words = [
        f64::NAN.to_ne_bytes(),
        f64::INFINITY.to_ne_bytes(),
        f64::NEG_INFINITY.to_ne_bytes(),
        1e308f64.to_ne_bytes(),
        (-1e308f64).to_ne_bytes(),
        u64::MAX.to_ne_bytes(),
        (u64::MAX / 2).to_ne_bytes(),
        1u64.to_ne_bytes(),
        0u64.to_ne_bytes(),
        (u32::MAX as u64 | (7u64 << 32)).to_ne_bytes(),
    ];
    let i = rng.random_range(0..words.len() + 1);
    words.get(i).copied().unwrap_or_else(|| rng.random())
}

proptest! {
    #![proptest_config(cases(12))]

    /// Garbage from a process of the run (non-finite and out-of-range fields, a wrong
    /// robot, tick or epoch) on every topic: each process refuses or survives what it is
    /// sent, and the run ends.
    #[test]
    fn garbage_from_a_process_of_the_run_stops_no_process(
        which in 0..3usize,
        seed in any::<u64>(),
        percent in 1..30u32,
    ) {
        use rand::{Rng, SeedableRng};
        let name = ["cooperative", "bimanual", "uvms_nodule"][which];
        let overrides = ["mission.max_time_s=0.3".to_string()];
        let mission = Mission::load(config(name), &overrides).unwrap();
        let mut sim = Simulation::new(mission).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        sim.tamper(move |msg| {
            // Events and timing have no reader here: nothing judges them.
            let read = !matches!(msg.topic(), TopicId::Events | TopicId::Timing);
            if read && rng.random_range(0..100) < percent {
                let (at, with) = (rng.random_range(0..4096usize), garbage(&mut rng));
                msg.topic().visit(Corrupt { msg, at, with });
            }
        });
        let ran = sim.run(|_| {});
        prop_assert!(ran.is_ok(), "{name}, seed {seed}, {percent} %: {:?}", ran.err());
    }
}
