//! The controller as a [`Process`]: waits for the plant state and the mission phase of a
//! tick, runs its hierarchy (two passes around the coordinator in cooperative actions),
//! and publishes its commands and status. The sole controller of a central mission also
//! owns the mission phase.
//!
//! A state machine over the runtime's waits: idle until state(k) and phase(k) are in, or
//! waiting for the coordinator's answer of tick k. Time is the runtime's clock
//! ([`Io::now_ns`], [`Woken::at_ns`]), so tests set it.

use std::time::Duration;

use tandem_bus::TopicId;
use tandem_messages::{Command, CoopRequest, CoopVelocity, PlantState, ProcessEvent, Role};
use tandem_missions::phase::{phase_of_state, Sequencer};
use tandem_missions::{Mission, Outcome};
use tandem_runtime::{Io, IoError, Mode, Msg, Next, Priority, Process, Spec, Topology, Woken};

use crate::decide::{CoopPoll, CoopWait, EpochFilter, Outage, PhaseTrack, StaleWatch};
use crate::AnyController;

/// Lockstep: how long the controller waits idle (then refreshes its publishers).
const LOCKSTEP_IDLE: Duration = Duration::from_millis(50);
/// The phase publisher is refreshed at least this often (late and restarted subscribers).
const REFRESH_EVERY: Duration = Duration::from_millis(50);
/// Waiting for the coordinator: without a wake-up this long, refresh the requests.
const COOP_POLL: Duration = Duration::from_millis(20);
/// Start: how long to look for the plant's state of a run in progress.
const RESTART_PATIENCE: Duration = Duration::from_millis(100);

/// A controller failure.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// The mission has no controller of that name.
    #[error("no controller `{name}` in {file} (controllers: {known})")]
    Unknown {
        name: String,
        file: String,
        known: String,
    },
    /// The controller's size is not supported.
    #[error("{0}")]
    Size(String),
    /// A port failed.
    #[error(transparent)]
    Io(#[from] IoError),
}

/// The controller process of one robot (or the central one).
pub struct ControllerNode {
    role: Role,
    name: String,
    mission: Mission,
    controller: AnyController,
    realtime: bool,
    owns_phase: bool,
    /// The phase owner's sequencer (made at start: a restart resumes it).
    sequencer: Option<Sequencer>,
    outcomes: Vec<Outcome>,
    requests: Vec<CoopRequest>,
    commands: Vec<Command>,
    state: Option<PlantState>,
    /// A state came since the last wake.
    fresh: bool,
    epochs: EpochFilter,
    phases: PhaseTrack,
    stale: StaleWatch,
    coop: CoopWait,
    /// When this tick's requests went out (monotonic ns).
    request_ns: u64,
    outage: Outage,
    done_tick: Option<u64>,
    /// The tick stamped on the phase this tick runs in (into the status: replay).
    phase_tick: u64,
    last_refresh_ns: u64,
    idle: Duration,
}

impl ControllerNode {
    /// The controller `robot` (`central` for a central mission) of `mission`.
    pub fn new(mission: &Mission, robot: &str, mode: Mode) -> Result<Self, ControllerError> {
        let specs = mission.controllers();
        let Some(spec) = specs.iter().find(|c| c.name == robot) else {
            return Err(ControllerError::Unknown {
                name: robot.into(),
                file: mission.file.clone(),
                known: specs
                    .iter()
                    .map(|c| c.name.clone())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        };
        let role = Role::controller(spec.name.clone());
        let owns_phase = Topology::of(mission).phase_owner() == role;
        let realtime = mode == Mode::Realtime;
        let period = Duration::from_secs_f64(1.0 / mission.rate_hz);
        let ns = |ticks: u64| (period * ticks as u32).as_nanos() as u64;
        let stale = Duration::from_nanos(ns(mission.faults.stale_ticks));
        Ok(Self {
            name: role.to_string(),
            role,
            controller: AnyController::new(mission, spec).map_err(ControllerError::Size)?,
            realtime,
            owns_phase,
            sequencer: None,
            outcomes: vec![Outcome::default(); mission.tasks.len()],
            requests: Vec::with_capacity(spec.robots.len()),
            commands: Vec::with_capacity(spec.robots.len()),
            state: None,
            fresh: false,
            epochs: EpochFilter::default(),
            phases: PhaseTrack::default(),
            stale: StaleWatch::new(stale.as_nanos() as u64, 0),
            coop: CoopWait::new(realtime, ns(mission.faults.coop_wait_ticks)),
            request_ns: 0,
            outage: Outage::new(mission.faults.coop_wait_ticks),
            done_tick: None,
            phase_tick: 0,
            last_refresh_ns: 0,
            // Real time: idle for the stale limit, then look whether the plant went silent.
            idle: if realtime { stale } else { LOCKSTEP_IDLE },
            mission: mission.clone(),
        })
    }

    /// Whether this controller owns the mission phase (the one of a central mission).
    pub fn owns_phase(&self) -> bool {
        self.owns_phase
    }

    /// Idle: refreshes, the stale-state watchdog, and the next tick if its state and
    /// phase are in.
    fn step(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, ControllerError> {
        let now = woken.at_ns;
        if !woken.by_event {
            // Idle: the plant is gone or waits for us; a restarted one gets our last
            // commands (only here: refreshing costs latency).
            io.refresh(TopicId::Command)?;
        }
        if !woken.by_event
            || now.saturating_sub(self.last_refresh_ns) > REFRESH_EVERY.as_nanos() as u64
        {
            // Late and restarted processes get the phase even while we are busy.
            if self.owns_phase {
                io.refresh(TopicId::Phase)?;
            }
            self.last_refresh_ns = now;
        }
        if std::mem::take(&mut self.fresh) {
            self.stale.fresh(now);
        } else if self.realtime && self.state.is_some() && self.stale.due(now) {
            self.command_zero(io)?;
        }
        let idle = Next::Wait(self.idle);
        let Some(s) = self.state else {
            return Ok(idle);
        };
        let k = s.header.tick;
        let phase = if self.realtime {
            Some(self.phases.realtime(&s))
        } else {
            self.phases.lockstep(k)
        };
        let Some(mut ph) = phase else {
            return Ok(idle); // lockstep: the phase of this tick is on its way
        };
        if self.done_tick == Some(k) || ph.completed != 0 {
            return Ok(idle);
        }
        self.phase_tick = ph.header.tick;
        ph.header.tick = k;
        self.controller.observe(&s, &ph);
        self.controller.solve();
        if !self.controller.cooperative() {
            self.finish(k, None, io)?;
            return Ok(idle);
        }
        self.controller.requests(&mut self.requests);
        for r in &self.requests {
            io.send(Msg::Request(r))?;
        }
        let sent_ns = io.now_ns();
        self.request_ns = sent_ns;
        self.coop.begin(k, sent_ns);
        self.await_coop(woken, sent_ns, io)
    }

    /// Waiting for the coordinator: the answer, giving up (real time), or wait on.
    fn await_coop(
        &mut self,
        woken: Woken,
        now: u64,
        io: &mut dyn Io,
    ) -> Result<Next, ControllerError> {
        let state_tick = self.state.map_or(0, |s| s.header.tick);
        match self.coop.poll(now, state_tick) {
            CoopPoll::Answered(k, answer) => {
                self.finish(k, Some((answer, true)), io)?;
                // Real time: a state that came meanwhile is the tick the other arms work
                // on now (the coordinator pairs only one tick's requests): run it at once.
                if self.realtime && self.fresh {
                    return self.step(woken, io);
                }
                Ok(Next::Wait(self.idle))
            }
            CoopPoll::Waiting(_) => Ok(Next::Wait(COOP_POLL)),
            CoopPoll::Idle => Ok(Next::Wait(self.idle)),
        }
    }

    /// The rest of tick `k`: the second pass with the coordinator's answer (and whether
    /// an outage is reported), then status and commands, and the next phase as owner.
    fn finish(
        &mut self,
        k: u64,
        coop: Option<(CoopVelocity, bool)>,
        io: &mut dyn Io,
    ) -> Result<(), ControllerError> {
        if let Some((answer, report)) = &coop {
            if self.outage.answer(answer.valid != 0) && *report {
                let text = format!(
                    "tick {k}: no coordinator answer for {} ticks: arms held",
                    self.mission.faults.coop_wait_ticks
                );
                io.send(Msg::Event(&ProcessEvent::fault(&self.name, k, &text)))?;
            }
            self.controller.second_pass(answer);
        }
        // Lockstep: the status first, so that a command the plant may step on implies the
        // status the phase owner needs for the next phase, even if we die in between. Real
        // time: the command first (it is the latency), the phase owner takes the newest.
        let mut status = self.controller.status();
        status.phase_tick = self.phase_tick;
        if !self.realtime {
            io.send(Msg::Status(&status))?;
        }
        self.controller.commands(&mut self.commands);
        let answer = coop.map(|(a, _)| a);
        for c in &mut self.commands {
            stamp_cooperation(c, answer.as_ref(), self.request_ns);
            io.send(Msg::Command(c))?;
        }
        if self.realtime {
            io.send(Msg::Status(&status))?;
        }
        if let Some(seq) = &mut self.sequencer {
            let outcomes = &mut self.outcomes;
            self.controller.for_each_outcome(|i, o| outcomes[i] = *o);
            seq.observe(k, outcomes);
            let mut next = *seq.phase();
            next.header.tick = k + 1;
            io.send(Msg::Phase(&next))?;
        }
        self.done_tick = Some(k);
        Ok(())
    }

    /// The plant is silent: command zero (a plant that comes back starts from rest).
    fn command_zero(&mut self, io: &mut dyn Io) -> Result<(), ControllerError> {
        for c in &mut self.commands {
            c.qdot = [0.0; 7];
            c.hold = 1;
            c.vehicle = [0.0; 6];
            io.send(Msg::Command(c))?;
        }
        let k = self.state.map_or(0, |s| s.header.tick);
        let text = format!(
            "no plant state since tick {k} for {} ticks: commanding zero",
            self.mission.faults.stale_ticks
        );
        io.send(Msg::Event(&ProcessEvent::fault(&self.name, k, &text)))?;
        Ok(())
    }
}

/// Marks command `c` of a cooperative tick: a hold without a valid answer (one arm's hold
/// holds every arm at that tick), else the stamps of its period's stages.
fn stamp_cooperation(c: &mut Command, answer: Option<&CoopVelocity>, request_ns: u64) {
    match answer {
        None => {}
        Some(a) if a.valid == 0 => c.hold = 1,
        Some(a) => {
            c.request_ns = request_ns;
            c.paired_ns = a.paired_ns;
            c.answer_ns = a.header.stamp_ns;
        }
    }
}

impl Process for ControllerNode {
    type Error = ControllerError;

    fn spec(&self) -> Spec {
        use TopicId::*;
        let mut outputs = vec![Command, Request, Status];
        if self.owns_phase {
            outputs.push(Phase);
        }
        Spec {
            role: self.role.clone(),
            inputs: vec![State, Phase, Velocity],
            outputs,
            priority: Priority::Fifo(70),
        }
    }

    fn start(&mut self, io: &mut dyn Io) -> Result<Next, ControllerError> {
        // A run in progress (this is a restart): start from the plant's latest state, and
        // as phase owner resume from the phase in it.
        let newest = io.newest_of(tandem_bus::PLANT_STATE, RESTART_PATIENCE)?;
        let running = newest.filter(|s| s.header.tick > 0);
        if self.owns_phase {
            let seq = match &running {
                Some(s) => Sequencer::resume(&self.mission, phase_of_state(s)),
                None => Sequencer::new(&self.mission),
            };
            io.send(Msg::Phase(seq.phase()))?;
            self.sequencer = Some(seq);
        }
        // The plant's first state counts too: across hosts this controller may start after
        // it crossed, and lockstep waits for its command.
        self.state = newest;
        let now = io.now_ns();
        self.stale.fresh(now);
        self.last_refresh_ns = now;
        Ok(Next::Wait(self.idle))
    }

    fn input(&mut self, msg: Msg<'_>, _io: &mut dyn Io) -> Result<(), ControllerError> {
        match msg {
            // A state of a plant restarted since is newer than anything of the dead one.
            Msg::State(s) if self.epochs.admits(s.header.epoch) => {
                self.state = Some(*s);
                self.fresh = true;
            }
            Msg::Phase(p) => self.phases.put(p),
            Msg::Velocity(c) => self.coop.put(c),
            _ => {}
        }
        Ok(())
    }

    fn wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, ControllerError> {
        if !self.coop.waiting() {
            return self.step(woken, io);
        }
        if !woken.by_event {
            // While waiting: a restarted coordinator gets our requests.
            io.refresh(TopicId::Request)?;
        }
        self.await_coop(woken, woken.at_ns, io)
    }

    fn stop(&mut self, io: &mut dyn Io) -> Result<(), ControllerError> {
        // Stopped while waiting for the coordinator: the tick ends without it (no outage
        // reported: the run ends).
        if let CoopPoll::Answered(k, answer) = self.coop.give_up() {
            self.finish(k, Some((answer, false)), io)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::{EventKind, MissionPhase};
    use tandem_plant::Plant;
    use tandem_runtime::{MemoryIo, Owned};
    use tandem_testkit::mission;

    const MS: u64 = 1_000_000;

    /// The first cooperative action of `m`.
    fn cooperative_action(m: &Mission) -> u32 {
        m.actions.iter().position(|a| a.cooperative).unwrap() as u32
    }

    /// The phase of `action` (grasped if it is cooperative), stamped `tick`.
    fn phase(m: &Mission, action: u32, tick: u64) -> MissionPhase {
        MissionPhase {
            action,
            grasped: u8::from(m.actions[..=action as usize].iter().any(|a| a.grasp)),
            ..tandem_testkit::phase(tick)
        }
    }

    /// The plant's initial state, stamped `tick` of plant `epoch`, following `phase`.
    fn state(m: &Mission, tick: u64, epoch: u64, phase: &MissionPhase) -> PlantState {
        let mut plant = Plant::new(m);
        plant.follow(phase);
        let mut s = *plant.state();
        s.header.tick = tick;
        s.header.epoch = epoch;
        s
    }

    fn woken(at_ns: u64) -> Woken {
        Woken::event_at(at_ns)
    }

    fn timeout(at_ns: u64) -> Woken {
        Woken {
            by_event: false,
            at_ns,
            received: 0,
        }
    }

    /// The kinds of what was sent, in order (`R`equest, `C`ommand, `S`tatus, `P`hase,
    /// `F`ault).
    fn kinds(sent: &[Owned]) -> String {
        sent.iter()
            .map(|m| match m {
                Owned::Request(_) => 'R',
                Owned::Command(_) => 'C',
                Owned::Status(_) => 'S',
                Owned::Phase(_) => 'P',
                Owned::Event(e) if e.is(EventKind::Fault) => 'F',
                _ => '?',
            })
            .collect()
    }

    fn started(m: &Mission, robot: &str, mode: Mode, io: &mut MemoryIo) -> ControllerNode {
        let mut node = ControllerNode::new(m, robot, mode).unwrap();
        node.start(io).unwrap();
        io.take();
        node
    }

    #[test]
    fn the_spec_names_the_ports_and_the_phase_only_for_its_owner() {
        let m = mission("cooperative");
        let node = ControllerNode::new(&m, "left", Mode::Lockstep).unwrap();
        let spec = node.spec();
        use TopicId::*;
        assert_eq!(spec.role, Role::controller("left"));
        assert_eq!(spec.inputs, [State, Phase, Velocity]);
        assert_eq!(spec.outputs, [Command, Request, Status]);
        assert_eq!(spec.priority, Priority::Fifo(70));
        let central = ControllerNode::new(&mission("bimanual"), "central", Mode::Lockstep).unwrap();
        assert!(central.owns_phase());
        assert_eq!(central.spec().outputs, [Command, Request, Status, Phase]);
        assert!(matches!(
            ControllerNode::new(&m, "middle", Mode::Lockstep),
            Err(ControllerError::Unknown { .. })
        ));
    }

    #[test]
    fn lockstep_sends_nothing_until_state_and_phase_of_a_tick_are_in_then_status_first() {
        let m = mission("cooperative");
        let mut io = MemoryIo::at(0);
        let mut node = started(&m, "left", Mode::Lockstep, &mut io);
        let p0 = phase(&m, 0, 0);
        node.input(Msg::State(&state(&m, 0, 1, &p0)), &mut io)
            .unwrap();
        node.wake(woken(MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "", "no phase yet");
        // The phase of another tick is not the phase of this one.
        node.input(Msg::Phase(&phase(&m, 0, 1)), &mut io).unwrap();
        node.wake(woken(2 * MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "");
        node.input(Msg::Phase(&p0), &mut io).unwrap();
        let next = node.wake(woken(3 * MS), &mut io).unwrap();
        assert_eq!(next, Next::Wait(LOCKSTEP_IDLE));
        let sent = io.take();
        assert_eq!(kinds(&sent), "SC");
        match (&sent[0], &sent[1]) {
            (Owned::Status(s), Owned::Command(c)) => {
                assert_eq!((s.header.tick, c.header.tick, c.robot), (0, 0, 0));
            }
            _ => unreachable!(),
        }
        // Once per tick.
        node.wake(woken(4 * MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "");
        // The state of tick 1 first, then its phase.
        node.input(Msg::State(&state(&m, 1, 1, &p0)), &mut io)
            .unwrap();
        node.wake(woken(5 * MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "SC", "the phase of 1 came earlier");
    }

    #[test]
    fn the_status_names_the_phase_message_the_tick_ran_in() {
        let m = mission("cooperative");
        let mut io = MemoryIo::at(0);
        let mut node = started(&m, "left", Mode::Realtime, &mut io);
        // Real time: the newest phase, here stamped 18, runs the state of tick 25.
        node.input(Msg::Phase(&phase(&m, 0, 18)), &mut io).unwrap();
        let p = phase(&m, 0, 25);
        node.input(Msg::State(&state(&m, 25, 1, &p)), &mut io)
            .unwrap();
        node.wake(woken(MS), &mut io).unwrap();
        let statuses: Vec<_> = io
            .take()
            .into_iter()
            .filter_map(|m| match m {
                Owned::Status(s) => Some(s),
                _ => None,
            })
            .collect();
        assert_eq!(statuses.len(), 1);
        assert_eq!((statuses[0].header.tick, statuses[0].phase_tick), (25, 18));
    }

    #[test]
    fn idle_it_refreshes_its_commands_and_as_owner_the_phase() {
        let m = mission("bimanual");
        let mut io = MemoryIo::at(0);
        let mut node = started(&m, "central", Mode::Lockstep, &mut io);
        node.wake(woken(10 * MS), &mut io).unwrap();
        assert!(io.refreshed.is_empty(), "woken and not due");
        node.wake(woken(61 * MS), &mut io).unwrap();
        assert_eq!(io.refreshed, [TopicId::Phase], "the phase every 50 ms");
        io.refreshed.clear();
        node.wake(timeout(70 * MS), &mut io).unwrap();
        assert_eq!(io.refreshed, [TopicId::Command, TopicId::Phase]);
    }

    #[test]
    fn a_cooperative_tick_sends_its_requests_then_on_the_answer_its_commands() {
        let m = mission("cooperative");
        let mut io = MemoryIo::at(0);
        let mut node = started(&m, "right", Mode::Lockstep, &mut io);
        let p = phase(&m, cooperative_action(&m), 7);
        node.input(Msg::State(&state(&m, 7, 1, &p)), &mut io)
            .unwrap();
        node.input(Msg::Phase(&p), &mut io).unwrap();
        let next = node.wake(woken(MS), &mut io).unwrap();
        assert_eq!(next, Next::Wait(COOP_POLL));
        let sent = io.take();
        assert_eq!(kinds(&sent), "R");
        let Owned::Request(r) = sent[0] else {
            unreachable!()
        };
        assert_eq!((r.robot, r.header.tick), (1, 7));
        // Lockstep waits as long as it takes; idle, it refreshes its requests.
        node.wake(timeout(10_000 * MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "");
        assert_eq!(io.refreshed, [TopicId::Request]);
        // An answer of another tick does not count, the one of 7 does.
        let mut answer = CoopVelocity {
            valid: 1,
            ..CoopVelocity::default()
        };
        answer.header.tick = 8;
        node.input(Msg::Velocity(&answer), &mut io).unwrap();
        node.wake(woken(10_001 * MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "");
        answer.header.tick = 7;
        node.input(Msg::Velocity(&answer), &mut io).unwrap();
        let next = node.wake(woken(10_002 * MS), &mut io).unwrap();
        assert_eq!(next, Next::Wait(LOCKSTEP_IDLE));
        let sent = io.take();
        assert_eq!(kinds(&sent), "SC");
        assert!(sent.iter().all(|m| match m {
            Owned::Status(s) => s.header.tick == 7,
            Owned::Command(c) => c.header.tick == 7 && c.robot == 1,
            _ => false,
        }));
    }

    #[test]
    fn a_state_that_came_during_the_wait_ends_it_with_a_hold_and_runs_at_once() {
        let m = mission("cooperative");
        let mut io = MemoryIo::at(0);
        let mut node = started(&m, "left", Mode::Realtime, &mut io);
        let p = phase(&m, cooperative_action(&m), 20);
        node.input(Msg::Phase(&p), &mut io).unwrap();
        node.input(Msg::State(&state(&m, 20, 1, &p)), &mut io)
            .unwrap();
        node.wake(woken(MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "R");
        // The coordinator is late: 21 comes before 20's answer. The other arm runs 21 now
        // and the coordinator will answer 21, not 20: hold 20, request 21.
        node.input(Msg::State(&state(&m, 21, 1, &p)), &mut io)
            .unwrap();
        io.now_ns = MS + 110_000;
        let next = node.wake(woken(MS + 100_000), &mut io).unwrap();
        assert_eq!(next, Next::Wait(COOP_POLL));
        let sent = io.take();
        assert_eq!(kinds(&sent), "CSR", "one late tick is no outage");
        for m in &sent {
            match m {
                Owned::Command(c) => assert_eq!((c.header.tick, c.hold), (20, 1)),
                Owned::Request(r) => assert_eq!(r.header.tick, 21),
                _ => {}
            }
        }
        // 21's answer: the command of 21 carries the stamps of its period's stages.
        let mut answer = CoopVelocity {
            valid: 1,
            paired_ns: MS + 150_000,
            ..CoopVelocity::default()
        };
        answer.header.tick = 21;
        answer.header.stamp_ns = MS + 160_000;
        node.input(Msg::Velocity(&answer), &mut io).unwrap();
        node.wake(woken(MS + 200_000), &mut io).unwrap();
        let sent = io.take();
        let Some(Owned::Command(c)) = sent.first() else {
            panic!("{sent:?}")
        };
        assert_eq!((c.header.tick, c.hold), (21, 0));
        assert_eq!((c.paired_ns, c.answer_ns), (MS + 150_000, MS + 160_000));
        assert_eq!(c.request_ns, MS + 110_000);
    }

    #[test]
    fn real_time_without_an_answer_commands_zero_and_reports_one_fault_per_outage() {
        let m = mission("cooperative");
        let limit = m.faults.coop_wait_ticks * MS; // 1 kHz
        let mut io = MemoryIo::at(0);
        let mut node = started(&m, "left", Mode::Realtime, &mut io);
        let p = phase(&m, cooperative_action(&m), 100);
        node.input(Msg::Phase(&p), &mut io).unwrap();
        // Each tick times out: held; the outage is reported once it lasts the limit.
        let time_out = |k: u64, node: &mut ControllerNode, io: &mut MemoryIo| {
            let t0 = (k - 99) * 10 * MS;
            io.now_ns = t0;
            node.input(Msg::State(&state(&m, k, 1, &p)), io).unwrap();
            node.wake(woken(t0), io).unwrap();
            assert_eq!(kinds(&io.take()), "R");
            node.wake(woken(t0 + limit), io).unwrap();
            assert_eq!(kinds(&io.take()), "", "not given up at the limit");
            node.wake(woken(t0 + limit + 1), io).unwrap();
            let sent = io.take();
            for m in &sent {
                match m {
                    Owned::Command(c) => {
                        assert_eq!((c.header.tick, c.hold), (k, 1));
                        assert!(c.qdot.iter().all(|&v| v == 0.0), "{:?}", c.qdot);
                    }
                    Owned::Event(e) => assert_eq!(e.header.tick, k),
                    _ => {}
                }
            }
            kinds(&sent)
        };
        let first = 100 + m.faults.coop_wait_ticks - 1;
        for k in 100..first + 2 {
            // Real time: the command first.
            let want = if k == first { "FCS" } else { "CS" };
            assert_eq!(time_out(k, &mut node, &mut io), want, "tick {k}");
        }
        // An answer ends the outage; the next one is reported again.
        let mut answer = CoopVelocity {
            valid: 1,
            ..CoopVelocity::default()
        };
        let k = first + 2;
        answer.header.tick = k;
        io.now_ns = 100 * MS;
        node.input(Msg::State(&state(&m, k, 1, &p)), &mut io)
            .unwrap();
        node.input(Msg::Velocity(&answer), &mut io).unwrap();
        node.wake(woken(100 * MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "RCS", "its own answer");
        let again: Vec<String> = (k + 1..k + 1 + m.faults.coop_wait_ticks)
            .map(|k| time_out(k, &mut node, &mut io))
            .collect();
        assert_eq!(again.last().unwrap(), "FCS");
    }

    #[test]
    fn real_time_commands_zero_once_when_the_plant_goes_silent() {
        let m = mission("cooperative");
        let stale = m.faults.stale_ticks * MS;
        let mut io = MemoryIo::at(0);
        let mut node = started(&m, "left", Mode::Realtime, &mut io);
        let p = phase(&m, 0, 5);
        node.input(Msg::Phase(&p), &mut io).unwrap();
        node.input(Msg::State(&state(&m, 5, 1, &p)), &mut io)
            .unwrap();
        assert_eq!(
            node.wake(woken(MS), &mut io).unwrap(),
            Next::Wait(Duration::from_nanos(stale))
        );
        assert_eq!(kinds(&io.take()), "CS");
        node.wake(timeout(MS + stale), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "", "at the limit");
        node.wake(timeout(MS + stale + 1), &mut io).unwrap();
        let sent = io.take();
        assert_eq!(kinds(&sent), "CF");
        let Owned::Command(c) = sent[0] else {
            unreachable!()
        };
        assert!(c.qdot.iter().all(|&v| v == 0.0));
        node.wake(timeout(MS + 3 * stale), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "", "once");
        // The plant is back: its state runs, and a new silence is reported again.
        node.input(Msg::State(&state(&m, 6, 2, &p)), &mut io)
            .unwrap();
        node.wake(woken(100 * MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "CS");
        node.wake(timeout(100 * MS + stale + 1), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "CF");
    }

    #[test]
    fn a_state_of_an_older_plant_epoch_is_ignored() {
        let m = mission("cooperative");
        let mut io = MemoryIo::at(0);
        let mut node = started(&m, "left", Mode::Lockstep, &mut io);
        let p = phase(&m, 0, 10);
        node.input(Msg::Phase(&p), &mut io).unwrap();
        node.input(Msg::State(&state(&m, 10, 2, &p)), &mut io)
            .unwrap();
        node.wake(woken(MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "SC");
        // The dead plant's late state of tick 11.
        node.input(Msg::Phase(&phase(&m, 0, 11)), &mut io).unwrap();
        node.input(Msg::State(&state(&m, 11, 1, &p)), &mut io)
            .unwrap();
        node.wake(woken(2 * MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "");
        node.input(Msg::State(&state(&m, 11, 2, &p)), &mut io)
            .unwrap();
        node.wake(woken(3 * MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "SC");
    }

    #[test]
    fn a_restarted_phase_owner_resumes_from_the_phase_of_the_plants_state() {
        let m = mission("bimanual");
        let mut running = phase(&m, 1, 0);
        running.switch_tick = 400;
        running.action_start_ticks[1] = 400;
        let s = state(&m, 500, 1, &running);
        let mut io = MemoryIo::at(0);
        io.offer(tandem_bus::PLANT_STATE, s);
        let mut node = ControllerNode::new(&m, "central", Mode::Lockstep).unwrap();
        node.start(&mut io).unwrap();
        let sent = io.take();
        let [Owned::Phase(p)] = sent[..] else {
            panic!("{sent:?}")
        };
        assert_eq!(
            (p.action, p.switch_tick, p.grasped, p.header.tick),
            (1, 400, 1, 500)
        );
        // It runs on from the running state (no new state needed), in its own phase.
        node.input(Msg::Phase(&p), &mut io).unwrap();
        node.wake(woken(MS), &mut io).unwrap();
        let sent = io.take();
        assert_eq!(kinds(&sent), "SCCP");
        let Some(Owned::Phase(next)) = sent.last() else {
            unreachable!()
        };
        assert_eq!(
            (next.action, next.switch_tick, next.header.tick),
            (1, 400, 501)
        );
    }

    #[test]
    fn a_fresh_phase_owner_starts_the_mission_and_a_state_of_tick_0_is_no_restart() {
        let m = mission("bimanual");
        let mut io = MemoryIo::at(0);
        io.offer(tandem_bus::PLANT_STATE, state(&m, 0, 1, &phase(&m, 2, 0)));
        let mut node = ControllerNode::new(&m, "central", Mode::Lockstep).unwrap();
        node.start(&mut io).unwrap();
        let sent = io.take();
        let [Owned::Phase(mut p)] = sent[..] else {
            panic!("{sent:?}")
        };
        p.header = Default::default();
        assert_eq!(p, *Sequencer::new(&m).phase());
    }

    #[test]
    fn stopped_while_waiting_for_the_coordinator_it_ends_the_tick_standing_still() {
        let m = mission("cooperative");
        let mut io = MemoryIo::at(0);
        let mut node = started(&m, "left", Mode::Lockstep, &mut io);
        let p = phase(&m, cooperative_action(&m), 3);
        node.input(Msg::Phase(&p), &mut io).unwrap();
        node.input(Msg::State(&state(&m, 3, 1, &p)), &mut io)
            .unwrap();
        node.wake(woken(MS), &mut io).unwrap();
        assert_eq!(kinds(&io.take()), "R");
        node.stop(&mut io).unwrap();
        let sent = io.take();
        assert_eq!(kinds(&sent), "SC", "no outage reported at the end");
        assert!(io.commands().iter().all(|c| c.qdot == [0.0; 7]));
    }
}
