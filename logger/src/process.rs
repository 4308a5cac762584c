//! The logger process: drains every topic and records it. Not in the control loop: it polls
//! every few milliseconds (the subscriber buffers hold 128 samples per topic).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use tandem_messages::bus::{
    Bus, COMMAND, COOP_REQUEST, COOP_VELOCITY, EVENTS, LOGGER_PROGRESS, PHASE, PLANT_STATE, STATUS,
    TIMING,
};
use tandem_messages::process::{stop_flag, stopping, Heartbeat, RunArgs};
use tandem_messages::{EventKind, LoggerProgress, ProcessEvent};
use tandem_missions::Mission;

use crate::Recorder;

/// `tandem logger`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// The MCAP file to write; a restarted logger writes `<stem>.<n>.mcap` next to it.
    #[arg(long)]
    pub out: PathBuf,
}

/// The first path of `out`, `out.1`, `out.2`, ... that does not exist yet (a new segment
/// per logger start).
fn segment(out: &std::path::Path) -> PathBuf {
    if !out.exists() {
        return out.to_path_buf();
    }
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    (1..)
        .map(|n| out.with_file_name(format!("{stem}.{n}.mcap")))
        .find(|p| !p.exists())
        .expect("some segment is free")
}

pub fn run(args: Args) -> Result<ExitCode> {
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let bus = Bus::join(&args.run.run(), "logger").context("logger: joining the run")?;
    let states = bus.inbox(&PLANT_STATE)?;
    let commands = bus.inbox(&COMMAND)?;
    let requests = bus.inbox(&COOP_REQUEST)?;
    let coops = bus.inbox(&COOP_VELOCITY)?;
    let phases = bus.inbox(&PHASE)?;
    let statuses = bus.inbox(&STATUS)?;
    let events_in = bus.inbox(&EVENTS)?;
    let timings = bus.inbox(&TIMING)?;
    let mut events = bus.outbox(&EVENTS, &[])?;
    let mut progress = bus.outbox(&LOGGER_PROGRESS, &["plant".to_string()])?;
    let stop = stop_flag()?;
    let path = segment(&args.out);
    let mut rec = Recorder::create(&path, &mission)?;
    rec.config(&args.run.config, &args.run.overrides)?;
    events.send(ProcessEvent::new(
        EventKind::Ready,
        "logger",
        &format!("recording to {}", path.display()),
    ))?;

    let drain = |rec: &mut Recorder| -> Result<usize> {
        let mut n = 0;
        let mut failed = None;
        let mut keep = |r: Result<()>| {
            if let Err(e) = r {
                failed.get_or_insert(e);
            }
        };
        n += states.drain(|m| keep(rec.state(m)))?;
        n += commands.drain(|m| keep(rec.command(m)))?;
        n += requests.drain(|m| keep(rec.request(m)))?;
        n += coops.drain(|m| keep(rec.coop(m)))?;
        n += phases.drain(|m| keep(rec.phase(m)))?;
        n += statuses.drain(|m| keep(rec.status(m)))?;
        n += events_in.drain(|m| {
            if m.kind != EventKind::Heartbeat as u32 {
                keep(rec.event(m))
            }
        })?;
        n += timings.drain(|m| keep(rec.timing(m)))?;
        failed.map_or(Ok(n), Err)
    };
    let mut reported = None;
    let mut heartbeat = Heartbeat::new("logger");
    while !stopping(&stop) {
        heartbeat.beat(&mut events)?;
        if drain(&mut rec)? == 0 {
            std::thread::sleep(Duration::from_millis(1));
        }
        if let Some(tick) = rec.last_state_tick() {
            if reported.is_none_or(|r: u64| tick >= r + 8) {
                let mut p = LoggerProgress::default();
                p.header.tick = tick;
                progress.send(p)?;
                reported = Some(tick);
            }
        }
        rec.flush_if_due()?;
    }
    drain(&mut rec)?;
    let n = rec.messages();
    rec.finish()?;
    eprintln!("recorded {n} messages to {}", path.display());
    Ok(ExitCode::SUCCESS)
}
