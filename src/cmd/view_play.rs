//! `tandem view FILE.mcap`: a finished run served as if it were running, at the pace it
//! was recorded (simulated time): from the start when a client connects to a view with
//! none, once; then it holds until every client has gone. Time never runs backwards
//! for a connected client (the apps take a live source's clock as monotonic).

use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Result;
use tandem_recording::encoding::DecodeError;
use tandem_recording::read::{for_each_message, stored_mission};
use tandem_view::{LiveView, Rates};

use super::InputError;

/// How often it looks for a client while none is connected.
const IDLE: Duration = Duration::from_millis(100);

pub fn play(path: &Path, host: &str, port: u16, rates: Rates) -> Result<ExitCode> {
    let not_one = |e: &dyn std::fmt::Display| InputError(format!("{}: {e}", path.display()));
    let source = stored_mission(path)
        .map_err(|e| not_one(&e))?
        .ok_or_else(|| not_one(&"the recording stores no mission config (tandem.mission)"))?;
    let mission = source.mission(&[]).map_err(|e| not_one(&e))?;
    let mut live =
        LiveView::start(&mission, host, port, rates).map_err(|e| InputError(e.to_string()))?;
    super::print_stdout(&format!(
        "tandem view: recording {} on ws://{host}:{} (played once from the start when a client connects; again when all have left and one comes; Ctrl-C ends)",
        path.display(),
        live.port()
    ))?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))?;
    }
    while !stop.load(Ordering::Relaxed) {
        if live.clients() == 0 {
            std::thread::sleep(IDLE);
            continue;
        }
        let start = Instant::now();
        for_each_message(path, |_, channel, t, data| {
            // Stopped, or every client gone: the rest of the pass goes by unsent.
            if stop.load(Ordering::Relaxed) || live.clients() == 0 {
                return Ok(());
            }
            let due = start + Duration::from_secs_f64(t.max(0.0));
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
            let now = tandem_bus::now_ns();
            live.publish_recorded(channel, (t * 1e9).round() as u64, data, now)
                .map_err(|e| DecodeError::Stopped(format!("{:#}", anyhow::Error::from(e))))
        })?;
        // The end: the clients keep the last frame until they have all gone.
        while live.clients() > 0 && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(IDLE);
        }
    }
    live.stop();
    Ok(ExitCode::SUCCESS)
}
