//! The coordinator process: answers the arms' cooperation requests with feasible object
//! velocities, and owns the mission phase (from the controllers' statuses).

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use tandem_bus::{Bus, TopicId, COOP_REQUEST, COOP_VELOCITY, EVENTS, PHASE, PLANT_STATE, STATUS};
use tandem_messages::{ControllerStatus, CoopRequest, EventKind, ProcessEvent, Role, MAX_ROBOTS};
use tandem_missions::phase::Sequencer;
use tandem_missions::{Mission, Outcome};
use tandem_runtime::rt::{stop_flag, stopping};
use tandem_runtime::{resume_phase_of, running_state, Heartbeat, Mode, RunArgs, Topology};

use crate::Coordinator;

/// `tandem coordinator`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let topology = Topology::of(&mission);
    let bus =
        Bus::join(&args.run.run(), &Role::Coordinator).context("coordinator: joining the run")?;
    let requests_in = bus.inbox(&COOP_REQUEST)?;
    let statuses_in = bus.inbox(&STATUS)?;
    let wake = bus.wake()?;
    let mut coop_out = bus.outbox(&COOP_VELOCITY, &topology.wakes(TopicId::Velocity))?;
    let mut phase_out = bus.outbox(&PHASE, &topology.wakes(TopicId::Phase))?;
    let mut events = bus.outbox(&EVENTS, &[])?;
    let stop = stop_flag()?;
    if args.run.mode == Mode::Realtime {
        for w in tandem_runtime::rt::realtime_setup(70) {
            eprintln!("warning: {w}");
        }
    }

    let coordinator = Coordinator::for_mission(&mission);
    let arms = mission.robots.len();
    let controllers = mission.controllers().len();
    // A run in progress (this is a restart): resume from the phase the plant follows.
    let mut sequencer = match running_state(&bus.inbox(&PLANT_STATE)?, &wake)? {
        Some(state) => Sequencer::resume(&mission, resume_phase_of(&state)),
        None => Sequencer::new(&mission),
    };
    phase_out.send(*sequencer.phase())?;
    events.send(ProcessEvent::new(EventKind::Ready, "coordinator", "ready"))?;

    let realtime = args.run.mode == Mode::Realtime;
    // Requests and statuses by tick, in small rings (no allocation per tick).
    const RING: usize = 8;
    let mut requests = [Slot::<CoopRequest>::default(); RING];
    let mut statuses = [Slot::<ControllerStatus>::default(); RING];
    let mut newest = [None::<CoopRequest>; MAX_ROBOTS];
    let mut outcomes = vec![Outcome::default(); mission.tasks.len()];
    let mut answered: Option<u64> = None;
    let mut sequenced: Option<u64> = None;
    let mut last_refresh = std::time::Instant::now();
    let mut heartbeat = Heartbeat::new(&Role::Coordinator);
    while !stopping(&stop) {
        heartbeat.beat(&mut events)?;
        // Idle, or every 50 ms anyway: late and restarted subscribers get the last phase.
        if !wake.wait(Duration::from_millis(50))?
            || last_refresh.elapsed() > Duration::from_millis(50)
        {
            phase_out.refresh()?;
            coop_out.refresh()?;
            last_refresh = std::time::Instant::now();
        }
        requests_in.drain(|r| {
            let robot = r.robot as usize;
            if robot >= arms {
                return;
            }
            if newest[robot].is_none_or(|o| r.header.tick >= o.header.tick) {
                newest[robot] = Some(*r);
            }
            requests[(r.header.tick % RING as u64) as usize].put(r.header.tick, robot, *r);
        })?;
        statuses_in.drain(|s| {
            let c = s.controller as usize;
            if c < controllers {
                statuses[(s.header.tick % RING as u64) as usize].put(s.header.tick, c, *s);
            }
        })?;
        if realtime {
            // The arms' newest requests, if they are at most two ticks apart.
            if newest[..arms].iter().all(Option::is_some) {
                let ticks = newest[..arms].iter().flatten().map(|r| r.header.tick);
                let (lo, hi) = ticks.fold((u64::MAX, 0), |(lo, hi), t| (lo.min(t), hi.max(t)));
                if hi - lo <= 2 && answered.is_none_or(|a| hi > a) {
                    let mut reqs = [CoopRequest::default(); MAX_ROBOTS];
                    for (slot, r) in reqs.iter_mut().zip(newest[..arms].iter().flatten()) {
                        *slot = *r;
                        slot.header.tick = hi;
                    }
                    coop_out.send(coordinator.step(hi, &reqs[..arms]))?;
                    answered = Some(hi);
                }
            }
        } else {
            // Lockstep: a tick with every arm's request of that tick.
            for slot in &mut requests {
                if slot.count == arms && answered.is_none_or(|a| slot.tick > a) {
                    coop_out.send(coordinator.step(slot.tick, &slot.items[..arms]))?;
                    answered = Some(slot.tick);
                    slot.count = 0;
                }
            }
        }
        // Ticks with every controller's status, oldest first: decide the next phase.
        let mut ready: Option<u64> = None;
        for slot in &statuses {
            if slot.count == controllers && sequenced.is_none_or(|q| slot.tick > q) {
                ready = Some(ready.map_or(slot.tick, |r| r.min(slot.tick)));
            }
        }
        while let Some(k) = ready {
            let slot = &mut statuses[(k % RING as u64) as usize];
            for st in &slot.items[..controllers] {
                for t in &st.tasks[..st.task_count as usize] {
                    let o = &mut outcomes[t.task as usize];
                    o.activation = t.activation;
                    o.error = t.error;
                    o.angle_error = t.angle_error;
                    o.reached = t.reached != 0;
                }
            }
            slot.count = 0;
            sequencer.observe(k, &outcomes);
            let mut next = *sequencer.phase();
            next.header.tick = k + 1;
            phase_out.send(next)?;
            sequenced = Some(k);
            ready = statuses
                .iter()
                .filter(|s| s.count == controllers && s.tick > k)
                .map(|s| s.tick)
                .min();
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The messages of one tick, one per sender.
#[derive(Clone, Copy)]
struct Slot<T: Copy + Default> {
    tick: u64,
    items: [T; MAX_ROBOTS],
    have: [bool; MAX_ROBOTS],
    count: usize,
}

impl<T: Copy + Default> Default for Slot<T> {
    fn default() -> Self {
        Self {
            tick: u64::MAX,
            items: [T::default(); MAX_ROBOTS],
            have: [false; MAX_ROBOTS],
            count: 0,
        }
    }
}

impl<T: Copy + Default> Slot<T> {
    /// Stores `item` from `sender` for `tick`, starting the slot afresh for a new tick.
    fn put(&mut self, tick: u64, sender: usize, item: T) {
        if self.tick != tick {
            *self = Self {
                tick,
                ..Self::default()
            };
        }
        if !self.have[sender] {
            self.have[sender] = true;
            self.count += 1;
        }
        self.items[sender] = item;
    }
}
