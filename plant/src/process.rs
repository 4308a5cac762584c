//! The plant process: publishes the world each tick and integrates the commands.
//!
//! Lockstep: state(k) out; step once every robot's command(k) and the phase of tick k are
//! in (or the watchdog passes). Real time: step on absolute deadlines
//! (`clock_nanosleep(TIMER_ABSTIME)`) and apply the newest fresh command of each robot.
//! Either way the run ends with a `Shutdown` event from the plant carrying the last tick.

use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use tandem_bus::{
    now_ns, Bus, Inbox, Outbox, TopicId, Wake, COMMAND, EVENTS, LOGGER_PROGRESS, PHASE,
    PLANT_STATE, RESTORE, TIMING,
};
use tandem_messages::protocol::LOGGER_WINDOW;
use tandem_messages::Role;
use tandem_messages::{
    Command, EventKind, LoggerProgress, MissionPhase, PlantState, PlantTiming, ProcessEvent,
    MAX_ROBOTS,
};
use tandem_missions::Mission;
use tandem_runtime::rt::{realtime_setup, stop_flag, stopping};
use tandem_runtime::{Heartbeat, Mode, RunArgs, Topology};

use crate::{Fault, FaultKind, Plant};

/// `tandem plant`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// A restart: resume from the state the supervisor kept of the dead plant (its
    /// checkpoint) instead of the mission's initial state.
    #[arg(long)]
    pub resume: bool,
    /// Lockstep: stay within a few ticks of the logger so that the recording is complete
    /// (a silent logger stops pacing after the watchdog).
    #[arg(long)]
    pub paced_by_logger: bool,
}

struct Ports {
    state: Outbox<PlantState>,
    events: Outbox<ProcessEvent>,
    timing: Outbox<PlantTiming>,
    commands: Inbox<Command>,
    phases: Inbox<MissionPhase>,
    /// Present when pacing on the logger.
    progress: Option<Inbox<LoggerProgress>>,
    wake: Wake,
    heartbeat: Heartbeat,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let run = args.run.run();
    let bus = Bus::join(&run, &Role::Plant).context("plant: joining the run")?;
    let topology = Topology::of(&mission);
    let mut ports = Ports {
        state: bus.outbox(&PLANT_STATE, &topology.wakes(TopicId::State))?,
        events: bus.outbox(&EVENTS, &[])?,
        timing: bus.outbox(&TIMING, &[])?,
        commands: bus.inbox(&COMMAND)?,
        phases: bus.inbox(&PHASE)?,
        progress: if args.paced_by_logger {
            Some(bus.inbox(&LOGGER_PROGRESS)?)
        } else {
            None
        },
        wake: bus.wake()?,
        heartbeat: Heartbeat::new(&Role::Plant),
    };
    let stop = stop_flag()?;
    if args.run.mode == Mode::Realtime {
        for w in realtime_setup(80) {
            eprintln!("warning: {w}");
        }
    }
    let mut plant = if args.resume {
        let state = checkpoint(&bus, &ports.wake, &stop)?;
        eprintln!(
            "resuming at tick {} (t = {:.3} s) from the checkpoint",
            state.header.tick, state.time_s
        );
        Plant::resume(&mission, &state)
    } else {
        Plant::new(&mission)
    };
    ports
        .events
        .send(ProcessEvent::new(EventKind::Ready, "plant", "ready"))?;
    let timing = match args.run.mode {
        Mode::Lockstep => lockstep(&mission, &mut plant, &mut ports, &stop, args.resume)?,
        Mode::Realtime => realtime(&mission, &mut plant, &mut ports, &stop)?,
    };
    // The end: the plant integrates nothing more, so every robot stays at rest. The last
    // state was published already; the event carries its tick.
    ports.timing.send(timing)?;
    let mut end = ProcessEvent::new(
        EventKind::Shutdown,
        "plant",
        "finished; robots held at rest",
    );
    end.header.tick = plant.state().header.tick;
    ports.events.send(end)?;
    Ok(ExitCode::SUCCESS)
}

/// The dead plant's last state, which the supervisor publishes before the restart.
fn checkpoint(bus: &Bus, wake: &Wake, stop: &AtomicBool) -> Result<PlantState> {
    let restore = bus.inbox(&RESTORE)?;
    let started = Instant::now();
    while started.elapsed() < Duration::from_secs(5) && !stopping(stop) {
        if let Some(s) = restore.latest()? {
            return Ok(s);
        }
        wake.wait(Duration::from_millis(20))?;
    }
    anyhow::bail!("--resume: no checkpoint on {} within 5 s", RESTORE.name)
}

/// Keeps, per robot, the newest sender epoch seen: a command from an earlier epoch (a
/// controller that has been restarted since) is ignored.
fn current_epoch(epochs: &mut [u64; MAX_ROBOTS], c: &Command) -> bool {
    let e = &mut epochs[c.robot as usize];
    if c.header.epoch < *e {
        return false;
    }
    *e = c.header.epoch;
    true
}

fn report_faults(events: &mut Outbox<ProcessEvent>, faults: &[Fault]) -> Result<()> {
    for f in faults {
        let text = match f.kind {
            FaultKind::NonFinite => format!(
                "tick {}: robot {} non-finite command, held",
                f.tick, f.robot
            ),
            FaultKind::Saturated => format!(
                "tick {}: robot {} command scaled by {:.3} to the limits",
                f.tick, f.robot, f.scale
            ),
            FaultKind::Missing => {
                format!("tick {}: robot {} no fresh command, held", f.tick, f.robot)
            }
        };
        let mut e = ProcessEvent::fault("plant", f.tick, &text);
        e.code = f.robot as i32;
        events.send(e)?;
    }
    Ok(())
}

fn lockstep(
    mission: &Mission,
    plant: &mut Plant,
    p: &mut Ports,
    stop: &AtomicBool,
    resumed: bool,
) -> Result<PlantTiming> {
    let n = mission.robots.len();
    let max_ticks = mission.max_ticks();
    let watchdog = Duration::from_secs_f64(mission.faults.lockstep_watchdog_s);
    let mut commands: Vec<Option<Command>> = vec![None; n];
    let mut epochs = [0u64; MAX_ROBOTS];
    let mut phase_now: Option<MissionPhase> = None;
    let mut phase_next: Option<MissionPhase> = None;
    // A resumed plant takes the logger to be where its predecessor left it.
    let mut logged: Option<u64> = resumed.then(|| plant.state().header.tick);
    p.state.send(*plant.state())?;
    loop {
        let k = plant.state().header.tick;
        let started = Instant::now();
        // Wait for the tick's commands and the next tick's phase.
        loop {
            p.phases.drain(|ph| {
                if ph.header.tick == k {
                    phase_now = Some(*ph);
                } else if ph.header.tick == k + 1 {
                    phase_next = Some(*ph);
                }
            })?;
            p.commands.drain(|c| {
                if c.header.tick == k && (c.robot as usize) < n && current_epoch(&mut epochs, c) {
                    commands[c.robot as usize] = Some(*c);
                }
            })?;
            let all = commands.iter().all(Option::is_some);
            if phase_now.is_some_and(|ph| ph.completed != 0) || stopping(stop) {
                return Ok(PlantTiming::default());
            }
            if all && phase_now.is_some() {
                break;
            }
            if started.elapsed() > watchdog {
                break; // step anyway: robots without a command are held
            }
            p.heartbeat.beat(&mut p.events)?;
            if !p.wake.wait(Duration::from_millis(50))? {
                p.state.refresh()?;
            }
        }
        if let Some(ph) = &phase_now {
            plant.follow(ph);
        }
        plant.step(&commands);
        report_faults(&mut p.events, plant.faults())?;
        commands.iter_mut().for_each(|c| *c = None);
        phase_now = phase_next.take();
        if plant.state().header.tick >= max_ticks {
            p.state.send(*plant.state())?;
            return Ok(PlantTiming::default());
        }
        wait_for_logger(p, plant.state().header.tick, &mut logged, stop, watchdog)?;
        p.state.send(*plant.state())?;
    }
}

/// Lockstep with a recording: waits while the plant is more than [`LOGGER_WINDOW`] ticks
/// ahead of what the logger has written (at most `watchdog`, then the logger counts as gone).
fn wait_for_logger(
    p: &mut Ports,
    k: u64,
    logged: &mut Option<u64>,
    stop: &AtomicBool,
    watchdog: Duration,
) -> Result<()> {
    let Some(progress) = &p.progress else {
        return Ok(());
    };
    let started = Instant::now();
    loop {
        progress
            .drain(|m| *logged = Some(logged.map_or(m.header.tick, |l| l.max(m.header.tick))))?;
        let close = logged.map_or(k <= LOGGER_WINDOW, |l| l + LOGGER_WINDOW >= k);
        if close || started.elapsed() > watchdog || stopping(stop) {
            return Ok(());
        }
        p.heartbeat.beat(&mut p.events)?;
        p.wake.wait(Duration::from_millis(20))?;
    }
}

/// Percentiles p50, p99 and the max of `v` (sorted in place).
fn percentiles(v: &mut [f64]) -> [f64; 3] {
    if v.is_empty() {
        return [0.0; 3];
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    [at(0.5), at(0.99), v[v.len() - 1]]
}

fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: clock_nanosleep reads the timespec; a null remainder is allowed with TIMER_ABSTIME.
    unsafe {
        while libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        ) == libc::EINTR
        {}
    }
}

fn realtime(
    mission: &Mission,
    plant: &mut Plant,
    p: &mut Ports,
    stop: &AtomicBool,
) -> Result<PlantTiming> {
    let stale_ticks = mission.faults.stale_ticks;
    let mut epochs = [0u64; MAX_ROBOTS];
    let n = mission.robots.len();
    let max_ticks = mission.max_ticks();
    let period_ns = (1e9 / mission.rate_hz).round() as u64;
    // Preallocated: no allocation in the loop.
    let mut lateness: Vec<f64> = Vec::with_capacity(max_ticks as usize + 1);
    let mut latency: Vec<Vec<f64>> = (0..n)
        .map(|_| Vec::with_capacity(max_ticks as usize + 1))
        .collect();
    let mut published_ns = [0u64; 256]; // publish time of state(k) at k % 256
                                        // The last few commands of each robot, by tick: while the object is held every arm's
                                        // command must come from the same tick, or the arms pull the object apart.
    const KEEP: usize = 8;
    let mut recent: Vec<[Option<Command>; KEEP]> = vec![[None; KEEP]; n];
    let mut commands: Vec<Option<Command>> = vec![None; n];
    let mut phase: Option<MissionPhase> = None;
    let (mut misses, mut run, mut longest) = (0u64, 0u64, 0u64);
    let mut late_commands = [0u64; MAX_ROBOTS];

    published_ns[0] = now_ns();
    p.state.send(*plant.state())?;
    let mut deadline = now_ns() + period_ns;
    loop {
        let k = plant.state().header.tick;
        // Sleep to the absolute deadline (an hrtimer: a socket wait's timeout is rounded to
        // scheduler ticks), then take what arrived meanwhile.
        sleep_until(deadline);
        let late = now_ns().saturating_sub(deadline);
        p.wake.poll()?;
        p.commands.drain(|c| {
            let r = c.robot as usize;
            if r >= n || !current_epoch(&mut epochs, c) {
                return;
            }
            // State publish to command send, both on the monotonic clock.
            if c.header.tick + 256 > k && c.header.tick <= k {
                let since = c
                    .header
                    .stamp_ns
                    .saturating_sub(published_ns[(c.header.tick % 256) as usize]);
                latency[r].push(since as f64 / 1e3);
            }
            if c.header.tick + 1 < k {
                late_commands[r] += 1;
            }
            recent[r][(c.header.tick % KEEP as u64) as usize] = Some(*c);
        })?;
        p.phases.drain(|ph| {
            if phase.is_none_or(|old| ph.header.tick >= old.header.tick) {
                phase = Some(*ph);
            }
        })?;
        if stopping(stop) || phase.is_some_and(|ph| ph.completed != 0) {
            break;
        }
        lateness.push(late as f64 / 1e3);
        if late > period_ns {
            misses += 1;
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
        choose_commands(
            &recent,
            k,
            stale_ticks,
            plant.state().object.attached != 0,
            &mut commands,
        );
        if let Some(ph) = &phase {
            plant.follow(ph);
        }
        plant.step(&commands);
        // Per tick, into the state (the recording's histograms).
        let mut applied = [0.0; MAX_ROBOTS];
        for (slot, c) in applied.iter_mut().zip(&commands) {
            if let Some(c) = c {
                let published = published_ns[(c.header.tick % 256) as usize];
                *slot = c.header.stamp_ns.saturating_sub(published) as f64 / 1e3;
            }
        }
        plant.stamp_timing(late as f64 / 1e3, applied);
        report_faults(&mut p.events, plant.faults())?;
        p.heartbeat.beat(&mut p.events)?;
        let next = plant.state().header.tick;
        if next >= max_ticks {
            break;
        }
        published_ns[(next % 256) as usize] = now_ns();
        p.state.send(*plant.state())?;
        // The next deadline stays on the absolute schedule; after a long stall skip the
        // slots already gone instead of bursting through them.
        deadline += period_ns;
        let now = now_ns();
        if now > deadline + period_ns {
            deadline += (now - deadline) / period_ns * period_ns;
        }
    }
    Ok(finish_timing(
        &mut lateness,
        &mut latency,
        misses,
        longest,
        late_commands,
    ))
}

/// Ticks apart two arms' commands may be and still be applied together.
const SKEW_TICKS: u64 = 1;

/// The commands to apply at tick `k`: each robot's newest fresh one; while the object is
/// held, only if they all are within [`SKEW_TICKS`] of each other (else hold them all: one
/// arm moving on while the other waits would pull the object apart).
fn choose_commands<const KEEP: usize>(
    recent: &[[Option<Command>; KEEP]],
    k: u64,
    stale_ticks: u64,
    together: bool,
    out: &mut [Option<Command>],
) {
    let fresh =
        |c: &Option<Command>| c.filter(|c| c.header.tick <= k && c.header.tick + stale_ticks >= k);
    for (r, slot) in recent.iter().zip(out.iter_mut()) {
        *slot = r.iter().filter_map(fresh).max_by_key(|c| c.header.tick);
    }
    if together {
        let ticks = out.iter().map(|c| c.map(|c| c.header.tick));
        let (lo, hi) = ticks.fold((Some(u64::MAX), Some(0)), |(lo, hi), t| match (lo, hi, t) {
            (Some(lo), Some(hi), Some(t)) => (Some(lo.min(t)), Some(hi.max(t))),
            _ => (None, None),
        });
        if !matches!((lo, hi), (Some(lo), Some(hi)) if hi - lo <= SKEW_TICKS) {
            out.iter_mut().for_each(|c| *c = None);
        }
    }
}

fn finish_timing(
    lateness: &mut [f64],
    latency: &mut [Vec<f64>],
    misses: u64,
    longest: u64,
    late_commands: [u64; MAX_ROBOTS],
) -> PlantTiming {
    let mut t = PlantTiming {
        ticks: lateness.len() as u64,
        lateness_us: percentiles(lateness),
        deadline_misses: misses,
        longest_miss_run: longest,
        late_commands,
        ..PlantTiming::default()
    };
    for (r, l) in latency.iter_mut().enumerate().take(MAX_ROBOTS) {
        t.latency_us[r] = percentiles(l);
    }
    t
}
