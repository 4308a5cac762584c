//! The controller process: waits for the plant state and the mission phase of a tick, runs
//! its hierarchy (two passes around the coordinator in cooperative actions), and publishes
//! the commands and its status. The sole controller of a central mission also owns the
//! mission phase.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use tandem_bus::{
    Bus, TopicId, COMMAND, COOP_REQUEST, COOP_VELOCITY, EVENTS, PHASE, PLANT_STATE, STATUS,
};
use tandem_messages::Role;
use tandem_messages::{
    Command, CoopRequest, CoopVelocity, EventKind, MissionPhase, PlantState, ProcessEvent,
};
use tandem_missions::phase::Sequencer;
use tandem_missions::{Mission, Outcome};
use tandem_runtime::rt::{stop_flag, stopping};
use tandem_runtime::{Heartbeat, Mode, RunArgs, Topology};

use crate::AnyController;

/// `tandem controller`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// The robot this controller commands, or `central` for the one controller of a
    /// central mission.
    #[arg(long)]
    pub robot: String,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let Some(spec) = mission
        .controllers()
        .into_iter()
        .find(|c| c.name == args.robot)
    else {
        bail!(
            "no controller `{}` in {} (controllers: {})",
            args.robot,
            mission.file,
            mission
                .controllers()
                .iter()
                .map(|c| c.name.clone())
                .collect::<Vec<_>>()
                .join(", ")
        );
    };
    let role = Role::controller(spec.name.clone());
    let name = role.to_string();
    let topology = Topology::of(&mission);
    let owns_phase = topology.phase_owner() == role;
    let bus =
        Bus::join(&args.run.run(), &role).with_context(|| format!("{name}: joining the run"))?;
    let states = bus.inbox(&PLANT_STATE)?;
    let phases = bus.inbox(&PHASE)?;
    let coop_in = bus.inbox(&COOP_VELOCITY)?;
    let wake = bus.wake()?;
    let mut command_out = bus.outbox(&COMMAND, &topology.wakes(TopicId::Command))?;
    let mut request_out = bus.outbox(&COOP_REQUEST, &topology.wakes(TopicId::Request))?;
    let mut status_out = bus.outbox(&STATUS, &topology.wakes(TopicId::Status))?;
    let mut phase_out = if owns_phase {
        Some(bus.outbox(&PHASE, &topology.wakes(TopicId::Phase))?)
    } else {
        None
    };
    let mut events = bus.outbox(&EVENTS, &[])?;
    let stop = stop_flag()?;
    if args.run.mode == Mode::Realtime {
        for w in tandem_runtime::rt::realtime_setup(70) {
            eprintln!("warning: {w}");
        }
    }

    let mut controller = AnyController::new(&mission, &spec).map_err(anyhow::Error::msg)?;
    // A run in progress (this is a restart): start from the plant's latest state, and as
    // phase owner resume from the phase in it.
    let running = tandem_runtime::running_state(&states, &wake)?;
    let mut sequencer = owns_phase.then(|| match &running {
        Some(s) => Sequencer::resume(&mission, tandem_runtime::resume_phase_of(s)),
        None => Sequencer::new(&mission),
    });
    if let (Some(seq), Some(out)) = (&sequencer, &mut phase_out) {
        out.send(*seq.phase())?;
    }
    let realtime = args.run.mode == Mode::Realtime;
    let period = Duration::from_secs_f64(1.0 / mission.rate_hz);
    let coop_wait = period * mission.faults.coop_wait_ticks as u32;
    // Real time: a state older than the stale limit means the plant is gone or hung.
    let state_stale = period * mission.faults.stale_ticks as u32;
    let mut last_state_at = Instant::now();
    let mut stale_reported = false;
    let mut plant_epoch = 0u64;
    let mut outcomes = vec![Outcome::default(); mission.tasks.len()];
    let mut requests: Vec<CoopRequest> = Vec::with_capacity(spec.robots.len());
    let mut commands: Vec<Command> = Vec::with_capacity(spec.robots.len());
    let mut state: Option<PlantState> = running;
    let mut phase: Option<MissionPhase> = None;
    const RECENT: usize = 4;
    let mut recent_phases = [None::<MissionPhase>; RECENT];
    let mut done_tick: Option<u64> = None;
    let mut coop_reported = false;
    let mut heartbeat = Heartbeat::new(&role);
    events.send(ProcessEvent::new(EventKind::Ready, &name, "ready"))?;

    let mut last_refresh = Instant::now();
    let idle = if realtime {
        state_stale
    } else {
        Duration::from_millis(50)
    };
    while !stopping(&stop) {
        heartbeat.beat(&mut events)?;
        let woken = wake.wait(idle)?;
        if !woken {
            // Idle: the plant is gone or waits for us; a restarted one gets our last
            // commands (only here: update_connections costs latency in the loop).
            command_out.refresh()?;
        }
        if !woken || last_refresh.elapsed() > Duration::from_millis(50) {
            // Late and restarted processes get the phase even while we are busy.
            if let Some(out) = &phase_out {
                out.refresh()?;
            }
            last_refresh = Instant::now();
        }
        let mut fresh = false;
        states.drain(|s| {
            // A state of a plant restarted since is newer than anything of the dead one.
            if s.header.epoch >= plant_epoch {
                plant_epoch = s.header.epoch;
                state = Some(*s);
                fresh = true;
            }
        })?;
        if fresh {
            last_state_at = Instant::now();
            stale_reported = false;
        } else if realtime
            && !stale_reported
            && state.is_some()
            && last_state_at.elapsed() > state_stale
        {
            // The plant is silent: command zero (a plant that comes back starts from rest).
            for c in commands.iter_mut() {
                c.qdot = [0.0; 7];
                c.vehicle = [0.0; 6];
                command_out.send(*c)?;
            }
            let k = state.map_or(0, |s| s.header.tick);
            let text = format!(
                "no plant state since tick {k} for {} ticks: commanding zero",
                mission.faults.stale_ticks
            );
            events.send(ProcessEvent::fault(&name, k, &text))?;
            stale_reported = true;
        }
        phases.drain(|p| {
            recent_phases[(p.header.tick % RECENT as u64) as usize] = Some(*p);
            if phase.is_none_or(|old| p.header.tick >= old.header.tick) {
                phase = Some(*p);
            }
        })?;
        // Lockstep: the phase of the state's tick, which need not be the newest (a restart
        // may find the owner one tick ahead); real time: the newest.
        if !realtime {
            if let Some(s) = &state {
                let k = s.header.tick;
                if let Some(p) = recent_phases[(k % RECENT as u64) as usize] {
                    if p.header.tick == k {
                        phase = Some(p);
                    }
                }
            }
        }
        // Real time: until the phase owner's phase arrives (a restart), the one the plant
        // follows.
        if phase.is_none() && realtime {
            phase = state.map(|s| tandem_runtime::resume_phase_of(&s));
        }
        let (Some(s), Some(mut ph)) = (state, phase) else {
            continue;
        };
        let k = s.header.tick;
        if done_tick == Some(k) {
            continue;
        }
        if !realtime && ph.header.tick != k {
            continue; // lockstep: the phase of this tick is on its way
        }
        if ph.completed != 0 {
            continue;
        }
        ph.header.tick = k;
        controller.observe(&s, &ph);
        controller.solve();
        if controller.cooperative() {
            controller.requests(&mut requests);
            for r in &requests {
                request_out.send(*r)?;
            }
            // While waiting: alive, and a restarted coordinator gets our requests.
            let coop = wait_coop(&coop_in, &wake, k, realtime, coop_wait, &stop, &mut || {
                request_out.refresh()?;
                heartbeat.beat(&mut events)
            })?;
            if coop.valid == 0 && !coop_reported && !stopping(&stop) {
                let text = format!(
                    "tick {k}: no coordinator answer in {} ticks: object held still",
                    mission.faults.coop_wait_ticks
                );
                events.send(ProcessEvent::fault(&name, k, &text))?;
            }
            coop_reported = coop.valid == 0;
            controller.second_pass(&coop);
        }
        // Lockstep: the status first, so that a command the plant may step on implies the
        // status the phase owner needs for the next phase, even if we die in between. Real
        // time: the command first (it is the latency), the phase owner takes the newest.
        if !realtime {
            status_out.send(controller.status())?;
        }
        controller.commands(&mut commands);
        for c in &commands {
            command_out.send(*c)?;
        }
        if realtime {
            status_out.send(controller.status())?;
        }
        if let (Some(seq), Some(out)) = (&mut sequencer, &mut phase_out) {
            controller.for_each_outcome(|i, o| outcomes[i] = *o);
            seq.observe(k, &outcomes);
            let mut next = *seq.phase();
            next.header.tick = k + 1;
            out.send(next)?;
        }
        done_tick = Some(k);
    }
    Ok(ExitCode::SUCCESS)
}

/// The coordinator's answer for tick `k`. Lockstep waits as long as it takes; real time
/// gives up after `limit` and returns an invalid answer (hold the object still).
fn wait_coop(
    coop_in: &tandem_bus::Inbox<CoopVelocity>,
    wake: &tandem_bus::Wake,
    k: u64,
    realtime: bool,
    limit: Duration,
    stop: &std::sync::atomic::AtomicBool,
    idle: &mut dyn FnMut() -> Result<(), tandem_bus::BusError>,
) -> Result<CoopVelocity> {
    let started = Instant::now();
    loop {
        let mut found = None;
        coop_in.drain(|c| {
            // Real time: an answer that used this tick's request or a newer one of the
            // other arms (the coordinator pairs requests a tick or two apart).
            if c.header.tick == k || (realtime && c.header.tick > k && c.header.tick <= k + 2) {
                found = Some(*c);
            }
        })?;
        if let Some(c) = found {
            return Ok(c);
        }
        if stopping(stop) || (realtime && started.elapsed() > limit) {
            return Ok(CoopVelocity::default());
        }
        if !wake.wait(Duration::from_millis(20))? {
            idle()?;
        }
    }
}
