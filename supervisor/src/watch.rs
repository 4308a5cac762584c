//! What the supervisor keeps of the run's messages: the newest state, phase, statuses and
//! timing, the fault events, who reported ready and when each process was last heard from.

use std::collections::BTreeMap;

use tandem_bus::{
    Bus, BusError, Inbox, EVENTS, LOGGER_PROGRESS, PHASE, PLANT_STATE, STATUS, TIMING,
};
use tandem_messages::{
    ControllerStatus, EventKind, Fits, LoggerProgress, MissionPhase, PlantState, PlantTiming,
    ProcessEvent, Role, Sizes,
};
use tandem_runtime::Topology;

/// What the supervisor keeps of the messages.
#[derive(Default)]
pub struct Latest {
    pub state: Option<PlantState>,
    pub phase: Option<MissionPhase>,
    pub statuses: Vec<Option<ControllerStatus>>,
    pub timing: Option<PlantTiming>,
    pub faults: u64,
    /// The plant reported the end of the run.
    pub finished: bool,
    /// The states of the last drain, oldest first.
    pub new_states: Vec<PlantState>,
    /// Fault events of the last drain: (stamp, tick).
    pub new_faults: Vec<(u64, u64)>,
    /// Processes that reported ready since the loop last took them.
    pub ready: Vec<Role>,
    /// Processes heard from since the loop last took them.
    pub new_heard: Vec<Role>,
    /// Stamp of the first plant state seen (the loop's start).
    pub first_state_ns: Option<u64>,
    /// Per process: when it was last heard from (any message, or its heartbeat), ns.
    pub heard: BTreeMap<Role, u64>,
}

impl Latest {
    fn hear(&mut self, process: &Role, now_ns: u64) {
        self.heard.insert(process.clone(), now_ns);
        if !self.new_heard.contains(process) {
            self.new_heard.push(process.clone());
        }
    }
}

/// The run's inboxes and who publishes what.
pub struct Inboxes {
    states: Inbox<PlantState>,
    phases: Inbox<MissionPhase>,
    statuses: Inbox<ControllerStatus>,
    events: Inbox<ProcessEvent>,
    timings: Inbox<PlantTiming>,
    progress: Inbox<LoggerProgress>,
    /// The controllers, by index, and the phase owner.
    controllers: Vec<Role>,
    phase_owner: Role,
    /// A message whose indexes do not fit the run is not kept (the processes drop and
    /// report it; see `tandem_messages::fit`).
    sizes: Sizes,
}

impl Inboxes {
    /// Subscribes to everything the supervisor follows.
    pub fn open(bus: &Bus, topology: &Topology) -> Result<Self, BusError> {
        Ok(Self {
            states: bus.inbox(&PLANT_STATE)?,
            phases: bus.inbox(&PHASE)?,
            statuses: bus.inbox(&STATUS)?,
            events: bus.inbox(&EVENTS)?,
            timings: bus.inbox(&TIMING)?,
            progress: bus.inbox(&LOGGER_PROGRESS)?,
            controllers: topology.controller_roles(),
            phase_owner: topology.phase_owner(),
            sizes: topology.sizes(),
        })
    }

    /// Drains every inbox into `latest` (heard at `now_ns`).
    pub fn drain(&self, latest: &mut Latest, now_ns: u64) -> Result<(), BusError> {
        latest.new_states.clear();
        latest.new_faults.clear();
        let fits = |m: &dyn Fits| m.fits(&self.sizes).is_ok();
        self.states.drain(|s| {
            if !fits(s) {
                return;
            }
            latest.new_states.push(*s);
            if s.header.tick == 0 && latest.first_state_ns.is_none() {
                latest.first_state_ns = Some(s.header.stamp_ns);
            }
            if latest.state.is_none_or(|o| s.header.tick >= o.header.tick) {
                latest.state = Some(*s);
            }
        })?;
        if !latest.new_states.is_empty() {
            latest.hear(&Role::Plant, now_ns);
        }
        if self.phases.drain(|p| {
            if fits(p) && latest.phase.is_none_or(|o| p.header.tick >= o.header.tick) {
                latest.phase = Some(*p);
            }
        })? > 0
        {
            latest.hear(&self.phase_owner, now_ns);
        }
        self.drain_statuses(latest, now_ns)?;
        if self.progress.latest()?.is_some() {
            latest.hear(&Role::Logger, now_ns);
        }
        let mut senders: Vec<Role> = Vec::new();
        self.events.drain(|e| {
            if e.is(EventKind::Fault) {
                latest.faults += 1;
                latest.new_faults.push((e.header.stamp_ns, e.header.tick));
            }
            let Ok(who) = e.role() else { return };
            if e.is(EventKind::Shutdown) && who == Role::Plant {
                latest.finished = true;
            }
            if e.is(EventKind::Ready) {
                latest.ready.push(who.clone());
            }
            if !senders.contains(&who) {
                senders.push(who);
            }
        })?;
        for s in &senders {
            latest.hear(s, now_ns);
        }
        self.timings.drain(|t| latest.timing = Some(*t))?;
        Ok(())
    }

    fn drain_statuses(&self, latest: &mut Latest, now_ns: u64) -> Result<(), BusError> {
        let mut heard = [false; tandem_messages::MAX_ROBOTS];
        self.statuses.drain(|s| {
            if s.fits(&self.sizes).is_err() {
                return;
            }
            if let Some(slot) = latest.statuses.get_mut(s.controller as usize) {
                if slot.is_none_or(|o| s.header.tick >= o.header.tick) {
                    let mut s = *s;
                    if let Some(old) = slot {
                        carry_final_errors(old, &mut s);
                    }
                    *slot = Some(s);
                }
                heard[s.controller as usize] = true;
            }
        })?;
        for (role, _) in self.controllers.iter().zip(heard).filter(|(_, h)| *h) {
            latest.hear(role, now_ns);
        }
        Ok(())
    }
}

/// A restarted controller has not seen the tasks that were active before it started:
/// their final errors come from its predecessor's statuses.
fn carry_final_errors(old: &ControllerStatus, new: &mut ControllerStatus) {
    let n = (new.task_count as usize).min(old.task_count as usize);
    for (o, t) in old.tasks[..n].iter().zip(new.tasks[..n].iter_mut()) {
        if o.task == t.task && o.was_active != 0 && t.was_active == 0 {
            t.was_active = 1;
            t.last_active_error = o.last_active_error;
            t.last_active_angle_error = o.last_active_angle_error;
        }
    }
}
