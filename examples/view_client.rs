//! A Foxglove WebSocket client of `tandem view` that measures it: subscribes to every
//! channel for a while and prints, as JSON, the messages per channel and second, the
//! state's age on arrival (its publish stamp to the frame's receipt, both on this host's
//! monotonic clock) and, given the view's pid, the CPU it used meanwhile.
//!
//! `cargo run --release --example view_client -- PORT SECONDS [VIEW_PID]`
//! (tools/bench/view.sh runs it beside a real-time run).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

/// User plus system CPU seconds of `pid` so far.
fn cpu_s(pid: &str) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = after
        .split_whitespace()
        .map(|x| x.parse().unwrap_or(0.0))
        .collect();
    // Fields 14 and 15 (utime, stime) are the 12th and 13th after the name.
    let ticks = f.get(11).unwrap_or(&0.0) + f.get(12).unwrap_or(&0.0);
    ticks / 100.0
}

fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(((v.len() as f64 - 1.0) * p).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let port = &args[1];
    let seconds: f64 = args[2].parse().unwrap();
    let pid = args.get(3);
    let mut request = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    let protocol = "foxglove.sdk.v1".parse().unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", protocol);
    let (mut socket, _) = tungstenite::connect(request).unwrap();
    let mut topics = BTreeMap::new();
    while topics.is_empty() {
        if let Message::Text(t) = socket.read().unwrap() {
            let v: Value = serde_json::from_str(&t).unwrap();
            for c in v["channels"].as_array().into_iter().flatten() {
                topics.insert(
                    c["id"].as_u64().unwrap(),
                    c["topic"].as_str().unwrap().to_string(),
                );
            }
        }
    }
    let subs: Vec<Value> = topics
        .keys()
        .map(|id| json!({"id": id, "channelId": id}))
        .collect();
    let sub = json!({"op": "subscribe", "subscriptions": subs});
    socket.send(Message::text(sub.to_string())).unwrap();
    let cpu0 = pid.map(|p| cpu_s(p));
    let start = Instant::now();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut age_ms = Vec::new();
    while start.elapsed() < Duration::from_secs_f64(seconds) {
        let Ok(Message::Binary(b)) = socket.read() else {
            continue;
        };
        if b[0] != 1 {
            continue;
        }
        let id = u32::from_le_bytes(b[1..5].try_into().unwrap()) as u64;
        let topic = topics[&id].clone();
        if topic == "/plant/state" {
            let v: Value = serde_json::from_slice(&b[13..]).unwrap();
            let stamp = v["header"]["stamp_ns"].as_u64().unwrap();
            age_ms.push(monotonic_ns().saturating_sub(stamp) as f64 / 1e6);
        }
        *counts.entry(topic).or_default() += 1;
    }
    let wall = start.elapsed().as_secs_f64();
    let cpu = cpu0.map(|c0| (cpu_s(pid.unwrap()) - c0) / wall);
    let rates: BTreeMap<&String, f64> = counts.iter().map(|(t, n)| (t, *n as f64 / wall)).collect();
    let out = json!({
        "seconds": wall,
        "rates_hz": rates,
        "state_age_ms": {"p50": percentile(&mut age_ms, 0.5), "p99": percentile(&mut age_ms, 0.99),
                         "max": percentile(&mut age_ms, 1.0), "n": age_ms.len()},
        "view_cpu_of_a_core": cpu,
    });
    println!("{}", serde_json::to_string_pretty(&out).unwrap());
}
