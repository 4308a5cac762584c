//! The plant as a [`Process`]: publishes the world each tick and integrates the commands.
//!
//! Lockstep: state(k) out; step once every robot's command of tick k and the phase of tick
//! k are in (or the lockstep watchdog passes: robots without a command are held); paced by
//! the logger, wait until it is close enough; then state(k+1) out. Real time: step on
//! absolute deadlines and apply the newest fresh command of each robot; while the object
//! is held, every arm's command of the newest tick they all have, or hold every arm. Either way the run ends with the timing and
//! a `Shutdown` event from the plant carrying the last tick.

use std::time::Duration;

use tandem_bus::TopicId;
use tandem_messages::protocol::{LOGGER_WINDOW, STAGES};
use tandem_messages::{
    Command, EventKind, MissionPhase, PlantTiming, ProcessEvent, Role, MAX_ROBOTS,
};
use tandem_missions::Mission;
use tandem_runtime::{Io, IoError, Mode, Msg, Next, Priority, Process, Spec, Woken};

use crate::choice::{RecentCommands, Together};
use crate::epoch::EpochGate;
use crate::report::fault_event;
use crate::timing::{Deadlines, PublishRing, TimingStats};
use crate::world::{World, WorldError};

/// How long a resumed plant waits for its checkpoint.
pub const CHECKPOINT_PATIENCE: Duration = Duration::from_secs(5);
/// Lockstep: the wait for a tick's commands (an idle timeout refreshes the state).
const GATHER_WAIT: Duration = Duration::from_millis(50);
/// Lockstep: the wait for the logger's progress.
const LOGGER_WAIT: Duration = Duration::from_millis(20);

/// A plant failure.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    /// A port failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// `--resume`, but the supervisor published no checkpoint in time.
    #[error("--resume: no checkpoint on {} within {} s", TopicId::Restore.name(), CHECKPOINT_PATIENCE.as_secs())]
    NoCheckpoint,
    /// The world could not be built or restored.
    #[error(transparent)]
    World(#[from] WorldError),
}

/// How the plant runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlantOptions {
    /// Lockstep or real time.
    pub mode: Mode,
    /// A restart: resume from the checkpoint (the dead plant's last state, which the
    /// supervisor publishes on the restore topic) instead of the mission's initial state.
    pub resume: bool,
    /// Lockstep: stay within [`LOGGER_WINDOW`] ticks of the logger (at most the watchdog).
    pub paced_by_logger: bool,
    /// Real time: keep the run's timing statistics for its summary (the plant process; a
    /// replay's one-step plant keeps none).
    pub timed: bool,
}

/// Lockstep: where the plant is in a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    /// State(k) is out; gathering tick k's commands and phase since this time (ns).
    Gather { since_ns: u64 },
    /// Stepped to k+1; waiting for the logger since this time (ns) before publishing.
    Logger { since_ns: u64 },
}

/// Lockstep state.
#[derive(Clone, Debug)]
struct Lockstep {
    watchdog_ns: u64,
    stage: Stage,
    /// The phase of the current tick, and of the next one if it came early.
    phase_now: Option<MissionPhase>,
    phase_next: Option<MissionPhase>,
    /// The last tick the logger reported written.
    logged: Option<u64>,
}

/// Real-time state.
#[derive(Clone, Debug)]
struct Realtime {
    stale_ticks: u64,
    period_ns: u64,
    recent: RecentCommands,
    phase: Option<MissionPhase>,
    published: PublishRing,
    deadlines: Deadlines,
    stats: TimingStats,
    /// Each robot's newest command tick applied so far.
    applied: [Option<u64>; MAX_ROBOTS],
}

/// The plant process: a [`World`] stepped on the run's commands.
#[derive(Debug)]
pub struct PlantNode {
    options: PlantOptions,
    world: Box<dyn World>,
    robots: usize,
    max_ticks: u64,
    epochs: EpochGate,
    /// The commands of the tick (lockstep: as they come; real time: as chosen).
    commands: [Option<Command>; MAX_ROBOTS],
    lock: Lockstep,
    rt: Realtime,
    /// No line on stderr at a resume (replay restores a node at every step).
    quiet: bool,
}

impl PlantNode {
    /// The plant of `mission`, at its initial state until [`Process::start`] (which
    /// resumes from the checkpoint with [`PlantOptions::resume`]). Every buffer of the run
    /// is allocated here. The mission's engine that cannot be built is an error.
    pub fn new(mission: &Mission, options: PlantOptions) -> Result<Self, PlantError> {
        let max_ticks = mission.max_ticks();
        let period_ns = (1e9 / mission.rate_hz).round() as u64;
        let robots = mission.robots.len();
        let timed = options.timed && options.mode == Mode::Realtime;
        Ok(Self {
            world: crate::engine::build(mission)?,
            robots,
            max_ticks,
            epochs: EpochGate::default(),
            commands: [None; MAX_ROBOTS],
            lock: Lockstep {
                watchdog_ns: (mission.faults.lockstep_watchdog_s * 1e9) as u64,
                stage: Stage::Gather { since_ns: 0 },
                phase_now: None,
                phase_next: None,
                logged: None,
            },
            rt: Realtime {
                stale_ticks: mission.faults.stale_ticks,
                period_ns,
                recent: RecentCommands::default(),
                phase: None,
                published: PublishRing::default(),
                deadlines: Deadlines::start(0, period_ns),
                stats: TimingStats::new(period_ns, robots, timed),
                applied: [None; MAX_ROBOTS],
            },
            options,
            quiet: false,
        })
    }

    /// Says nothing on stderr when it resumes (`tandem replay` resumes one at every step).
    pub fn quiet(mut self) -> Self {
        self.quiet = true;
        self
    }

    /// The world.
    pub fn world(&self) -> &dyn World {
        self.world.as_ref()
    }

    fn tick(&self) -> u64 {
        self.world.state().header.tick
    }

    fn publish(&self, io: &mut dyn Io) -> Result<(), IoError> {
        io.send(Msg::State(self.world.state()))
    }

    fn report_faults(&self, io: &mut dyn Io) -> Result<(), IoError> {
        for f in self.world.faults() {
            io.send(Msg::Event(&fault_event(f)))?;
        }
        Ok(())
    }

    /// Lockstep: a command counts for the current tick only (and from its robot's epoch).
    fn lockstep_command(&mut self, c: &Command) {
        let r = c.robot as usize;
        if c.header.tick == self.tick() && r < self.robots && self.epochs.admit(c) {
            self.commands[r] = Some(*c);
        }
    }

    /// Real time: every command of a current epoch is kept by tick, and measured.
    fn realtime_command(&mut self, c: &Command) {
        let r = c.robot as usize;
        if r >= self.robots || !self.epochs.admit(c) {
            return;
        }
        let k = self.tick();
        let rt = &mut self.rt;
        // State publish to command send, both on the monotonic clock.
        if let Some(ns) = rt.published.latency(c.header.tick, c.header.stamp_ns, k) {
            rt.stats.latency(r, ns);
        }
        if c.header.tick + 1 < k {
            rt.stats.late_command(r);
        }
        rt.recent.record(c);
    }

    fn phase(&mut self, ph: &MissionPhase) {
        match self.options.mode {
            Mode::Lockstep => {
                let k = self.tick();
                if ph.header.tick == k {
                    self.lock.phase_now = Some(*ph);
                } else if ph.header.tick == k + 1 {
                    self.lock.phase_next = Some(*ph);
                }
            }
            Mode::Realtime => {
                if self
                    .rt
                    .phase
                    .is_none_or(|old| ph.header.tick >= old.header.tick)
                {
                    self.rt.phase = Some(*ph);
                }
            }
        }
    }

    /// Lockstep: whether the logger is close enough to publish state `k`.
    fn logger_close(&self, k: u64) -> bool {
        !self.options.paced_by_logger
            || self
                .lock
                .logged
                .map_or(k <= LOGGER_WINDOW, |l| l + LOGGER_WINDOW >= k)
    }

    /// Lockstep: gathering the commands of this tick, or waiting for the logger.
    fn lockstep_wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, PlantError> {
        let now = io.now_ns();
        match self.lock.stage {
            Stage::Gather { since_ns } => self.gather(woken.by_event, now, since_ns, io),
            Stage::Logger { since_ns } => self.await_logger(now, since_ns, io),
        }
    }

    /// Steps once every robot's command and the phase of this tick are in (or past the
    /// watchdog, holding the robots without one), then waits for the logger.
    fn gather(
        &mut self,
        by_event: bool,
        now: u64,
        since_ns: u64,
        io: &mut dyn Io,
    ) -> Result<Next, PlantError> {
        if !by_event {
            io.refresh(TopicId::State)?;
        }
        if self.lock.phase_now.is_some_and(|ph| ph.completed != 0) {
            return Ok(Next::Finish);
        }
        let ready = self.lock.phase_now.is_some()
            && self.commands[..self.robots].iter().all(Option::is_some);
        let watchdog = now.saturating_sub(since_ns) > self.lock.watchdog_ns;
        if !ready && !watchdog {
            return Ok(Next::Wait(GATHER_WAIT));
        }
        if let Some(ph) = &self.lock.phase_now {
            self.world.follow(ph);
        }
        self.world.step(&self.commands[..self.robots]);
        self.report_faults(io)?;
        self.commands = [None; MAX_ROBOTS];
        self.lock.phase_now = self.lock.phase_next.take();
        if self.tick() >= self.max_ticks {
            self.publish(io)?;
            return Ok(Next::Finish);
        }
        self.lock.stage = Stage::Logger { since_ns: now };
        self.await_logger(now, now, io)
    }

    /// Publishes the new state once the logger is close (a silent logger stops pacing
    /// after the watchdog), and gathers its tick.
    fn await_logger(
        &mut self,
        now: u64,
        since_ns: u64,
        io: &mut dyn Io,
    ) -> Result<Next, PlantError> {
        if !self.logger_close(self.tick()) && now.saturating_sub(since_ns) <= self.lock.watchdog_ns
        {
            return Ok(Next::Wait(LOGGER_WAIT));
        }
        self.publish(io)?;
        // The phase of the new tick came early and ends the run: no command will.
        if self.lock.phase_now.is_some_and(|ph| ph.completed != 0) {
            return Ok(Next::Finish);
        }
        self.lock.stage = Stage::Gather {
            since_ns: io.now_ns(),
        };
        Ok(Next::Wait(GATHER_WAIT))
    }

    fn realtime_wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, PlantError> {
        if self.rt.phase.is_some_and(|ph| ph.completed != 0) {
            return Ok(Next::Finish);
        }
        let late = self.rt.deadlines.lateness(woken.at_ns);
        self.rt.stats.tick(late);
        self.choose_realtime();
        if let Some(ph) = &self.rt.phase {
            self.world.follow(ph);
        }
        let n = self.robots;
        self.world.step(&self.commands[..n]);
        self.stamp_stages(late, woken.at_ns);
        self.report_faults(io)?;
        let next = self.tick();
        let due = self.rt.deadlines.next();
        self.rt
            .published
            .record(next, due, woken.at_ns, io.now_ns());
        self.publish(io)?;
        if next >= self.max_ticks {
            return Ok(Next::Finish);
        }
        // The next deadline stays on the absolute schedule.
        Ok(Next::Until(self.rt.deadlines.advance(io.now_ns())))
    }

    /// Real time: the commands of this step. While the object is held, every arm's of one
    /// tick or none (protocol::newest_common_tick); else each robot's newest.
    fn choose_realtime(&mut self) {
        let (k, n, stale) = (self.tick(), self.robots, self.rt.stale_ticks);
        let out = &mut self.commands[..n];
        if self.world.state().object.attached == 0 {
            self.rt.recent.choose(k, stale, out);
        } else if self.rt.recent.choose_together(k, stale, out) == Together::Hold {
            (0..n).for_each(|r| self.rt.stats.held(r));
        }
    }

    /// Real time: the latency and stages of the commands just applied at `applied_ns`,
    /// into the state (the recording's figures) and, the first time a command is applied,
    /// into the run's statistics.
    fn stamp_stages(&mut self, late_ns: u64, applied_ns: u64) {
        let rt = &mut self.rt;
        let mut latency = [0.0; MAX_ROBOTS];
        let mut stages = [[0.0; STAGES]; MAX_ROBOTS];
        for (r, c) in self.commands[..self.robots].iter().enumerate() {
            let Some(c) = c.filter(|c| c.hold == 0) else {
                continue;
            };
            latency[r] = rt.published.since(c.header.tick, c.header.stamp_ns) as f64 / 1e3;
            stages[r] = rt.published.stages_us(&c, applied_ns);
            if rt.applied[r].is_none_or(|t| c.header.tick > t) {
                rt.applied[r] = Some(c.header.tick);
                rt.stats.stages(r, &stages[r]);
            }
        }
        self.world
            .stamp_timing(late_ns as f64 / 1e3, latency, stages);
    }
}

impl Process for PlantNode {
    type Error = PlantError;

    fn spec(&self) -> Spec {
        let mut inputs = vec![TopicId::Command, TopicId::Phase];
        if self.options.paced_by_logger {
            inputs.push(TopicId::Progress);
        }
        if self.options.resume {
            inputs.push(TopicId::Restore);
        }
        Spec {
            role: Role::Plant,
            inputs,
            outputs: vec![TopicId::State, TopicId::Events, TopicId::Timing],
            priority: Priority::Fifo(80),
        }
    }

    fn start(&mut self, io: &mut dyn Io) -> Result<Next, PlantError> {
        if self.options.resume {
            let state = io
                .newest_of(tandem_bus::RESTORE, CHECKPOINT_PATIENCE)?
                .ok_or(PlantError::NoCheckpoint)?;
            if !self.quiet {
                eprintln!(
                    "resuming at tick {} (t = {:.3} s) from the checkpoint",
                    state.header.tick, state.time_s
                );
            }
            self.world.restore(&state)?;
            // A resumed plant takes the logger to be where its predecessor left it.
            self.lock.logged = Some(state.header.tick);
        }
        match self.options.mode {
            Mode::Lockstep => {
                self.publish(io)?;
                self.lock.stage = Stage::Gather {
                    since_ns: io.now_ns(),
                };
                Ok(Next::Wait(GATHER_WAIT))
            }
            Mode::Realtime => {
                let now = io.now_ns();
                self.rt.published.record(self.tick(), now, now, now);
                self.publish(io)?;
                self.rt.deadlines = Deadlines::start(io.now_ns(), self.rt.period_ns);
                Ok(Next::Until(self.rt.deadlines.next()))
            }
        }
    }

    fn input(&mut self, msg: Msg<'_>, _io: &mut dyn Io) -> Result<(), PlantError> {
        match (msg, self.options.mode) {
            (Msg::Command(c), Mode::Lockstep) => self.lockstep_command(c),
            (Msg::Command(c), Mode::Realtime) => self.realtime_command(c),
            (Msg::Phase(ph), _) => self.phase(ph),
            (Msg::Progress(p), _) => {
                let t = p.header.tick;
                self.lock.logged = Some(self.lock.logged.map_or(t, |l| l.max(t)));
            }
            // The checkpoint is taken at the start only.
            _ => {}
        }
        Ok(())
    }

    fn wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, PlantError> {
        match self.options.mode {
            Mode::Lockstep => self.lockstep_wake(woken, io),
            Mode::Realtime => self.realtime_wake(woken, io),
        }
    }

    /// The end, however it came: one step with every robot held, published, so that the
    /// last state (and the recording) says every robot is at rest; the plant integrates
    /// nothing more. The timing (zeros in lockstep), then the shutdown event with the
    /// plant's last tick.
    fn stop(&mut self, io: &mut dyn Io) -> Result<(), PlantError> {
        self.world.rest();
        self.publish(io)?;
        let timing = match self.options.mode {
            Mode::Lockstep => PlantTiming::default(),
            Mode::Realtime => self.rt.stats.finish(),
        };
        io.send(Msg::Timing(&timing))?;
        let mut end = ProcessEvent::new(
            EventKind::Shutdown,
            "plant",
            "finished; robots held at rest",
        );
        end.header.tick = self.tick();
        io.send(Msg::Event(&end))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::protocol::Stage;
    use tandem_messages::{LoggerProgress, PlantState, NO_COMMAND};
    use tandem_runtime::{MemoryIo, Owned};
    use tandem_testkit::{phase, WithHeader};

    const MS: u64 = 1_000_000;

    fn node(mode: Mode, resume: bool, paced_by_logger: bool) -> PlantNode {
        PlantNode::new(
            &tandem_testkit::mission("cooperative"),
            PlantOptions {
                mode,
                resume,
                paced_by_logger,
                timed: true,
            },
        )
        .unwrap()
    }

    /// A command of the controllers' first epoch.
    fn command(robot: u32, tick: u64, v: f64) -> Command {
        tandem_testkit::command(robot, tick, v).with_epoch(1)
    }

    fn woken(by_event: bool, at_ns: u64) -> Woken {
        Woken {
            by_event,
            at_ns,
            received: usize::from(by_event),
        }
    }

    fn states(io: &MemoryIo) -> Vec<PlantState> {
        io.sent
            .iter()
            .filter_map(|m| match m {
                Owned::State(s) => Some(*s),
                _ => None,
            })
            .collect()
    }

    fn feed(p: &mut PlantNode, io: &mut MemoryIo, commands: &[Command], phases: &[MissionPhase]) {
        for c in commands {
            p.input(Msg::Command(c), io).unwrap();
        }
        for ph in phases {
            p.input(Msg::Phase(ph), io).unwrap();
        }
    }

    /// Lockstep: both commands and the phase of tick `k`, then a wake.
    fn lockstep_tick(p: &mut PlantNode, io: &mut MemoryIo, k: u64) -> Next {
        feed(
            p,
            io,
            &[command(0, k, 0.0), command(1, k, 0.0)],
            &[phase(k)],
        );
        p.wake(woken(true, io.now_ns), io).unwrap()
    }

    #[test]
    fn lockstep_steps_once_every_command_and_the_phase_of_the_tick_are_in() {
        let mut p = node(Mode::Lockstep, false, false);
        let mut io = MemoryIo::at(0);
        assert_eq!(p.start(&mut io).unwrap(), Next::Wait(GATHER_WAIT));
        assert_eq!(states(&io).len(), 1);
        let q0 = states(&io)[0].robots[0].q;
        feed(&mut p, &mut io, &[command(0, 0, 0.1)], &[]);
        p.wake(woken(true, 0), &mut io).unwrap();
        feed(&mut p, &mut io, &[], &[phase(0)]);
        p.wake(woken(true, 0), &mut io).unwrap();
        assert_eq!(states(&io).len(), 1, "robot 1's command is not in");
        feed(&mut p, &mut io, &[command(1, 0, 0.0)], &[]);
        assert_eq!(
            p.wake(woken(true, 0), &mut io).unwrap(),
            Next::Wait(GATHER_WAIT)
        );
        let s = states(&io);
        assert_eq!(s.len(), 2);
        assert_eq!(s[1].header.tick, 1);
        assert_eq!(
            s[1].robots[0].q[0],
            q0[0] + 0.1 * tandem_testkit::mission("cooperative").dt
        );
        // Commands of another tick do not count for this one.
        feed(
            &mut p,
            &mut io,
            &[command(0, 0, 0.1), command(1, 2, 0.0)],
            &[phase(1)],
        );
        p.wake(woken(true, 0), &mut io).unwrap();
        assert_eq!(states(&io).len(), 2);
        assert!(io.refreshed.is_empty(), "never idle");
    }

    #[test]
    fn lockstep_ignores_a_command_of_an_earlier_epoch() {
        let mut p = node(Mode::Lockstep, false, false);
        let mut io = MemoryIo::at(0);
        p.start(&mut io).unwrap();
        let mut restarted = command(0, 0, 0.0);
        restarted.header.epoch = 2;
        feed(
            &mut p,
            &mut io,
            &[restarted, command(1, 0, 0.0)],
            &[phase(0)],
        );
        p.wake(woken(true, 0), &mut io).unwrap();
        // Tick 1: the dead predecessor's command comes first.
        let (mut old, mut new) = (command(0, 1, 0.3), command(0, 1, 0.2));
        old.header.epoch = 1;
        new.header.epoch = 2;
        feed(&mut p, &mut io, &[old, command(1, 1, 0.0)], &[phase(1)]);
        p.wake(woken(true, 0), &mut io).unwrap();
        assert_eq!(
            states(&io).len(),
            2,
            "robot 0's command of epoch 1 does not count"
        );
        feed(&mut p, &mut io, &[new], &[]);
        p.wake(woken(true, 0), &mut io).unwrap();
        let s = states(&io);
        assert_eq!(s.len(), 3);
        assert_eq!(s[2].robots[0].qdot, [0.2; 7]);
    }

    #[test]
    fn lockstep_past_the_watchdog_holds_the_silent_robot_and_refreshes_while_idle() {
        let mut p = node(Mode::Lockstep, false, false);
        let mut io = MemoryIo::at(0);
        p.start(&mut io).unwrap();
        feed(&mut p, &mut io, &[command(0, 0, 0.1)], &[phase(0)]);
        p.wake(woken(true, 0), &mut io).unwrap();
        io.now_ns = p.lock.watchdog_ns;
        p.wake(woken(false, io.now_ns), &mut io).unwrap();
        assert_eq!(states(&io).len(), 1, "the watchdog has not passed yet");
        assert_eq!(io.refreshed, [TopicId::State]);
        io.now_ns += MS;
        p.wake(woken(false, io.now_ns), &mut io).unwrap();
        let s = states(&io);
        assert_eq!(s.len(), 2);
        assert_eq!((s[1].robots[0].held, s[1].robots[1].held), (0, 1));
        let held: Vec<ProcessEvent> = io
            .events()
            .into_iter()
            .filter(|e| e.is(EventKind::Fault))
            .collect();
        assert_eq!(held.len(), 1);
        assert_eq!(held[0].code, 1);
        assert_eq!(held[0].text(), "tick 0: robot 1 no fresh command, held");
    }

    #[test]
    fn paced_by_the_logger_a_state_waits_until_the_recording_is_close() {
        let mut p = node(Mode::Lockstep, false, true);
        assert!(p.spec().inputs.contains(&TopicId::Progress));
        let mut io = MemoryIo::at(0);
        p.start(&mut io).unwrap();
        for k in 0..LOGGER_WINDOW {
            assert_eq!(lockstep_tick(&mut p, &mut io, k), Next::Wait(GATHER_WAIT));
        }
        assert_eq!(states(&io).len() as u64, LOGGER_WINDOW + 1);
        // State(33) would be more than the window ahead of a logger that wrote nothing.
        assert_eq!(
            lockstep_tick(&mut p, &mut io, LOGGER_WINDOW),
            Next::Wait(LOGGER_WAIT)
        );
        assert_eq!(states(&io).len() as u64, LOGGER_WINDOW + 1);
        let mut progress = LoggerProgress::default();
        progress.header.tick = 1;
        p.input(Msg::Progress(&progress), &mut io).unwrap();
        assert_eq!(
            p.wake(woken(true, 0), &mut io).unwrap(),
            Next::Wait(GATHER_WAIT)
        );
        let s = states(&io);
        assert_eq!(s.last().unwrap().header.tick, LOGGER_WINDOW + 1);
    }

    /// Real time: a wake at the current deadline.
    fn on_time(p: &mut PlantNode, io: &mut MemoryIo) -> Next {
        io.now_ns = p.rt.deadlines.next();
        p.wake(woken(false, io.now_ns), io).unwrap()
    }

    #[test]
    fn realtime_while_the_object_is_held_the_arms_move_only_together() {
        let mut p = node(Mode::Realtime, false, false);
        let mut io = MemoryIo::at(0);
        let period = p.rt.period_ns;
        assert_eq!(p.start(&mut io).unwrap(), Next::Until(period));
        let mut grasp = phase(0);
        grasp.grasped = 1;
        // Not held yet at tick 0: robot 0 moves alone.
        feed(&mut p, &mut io, &[command(0, 0, 0.1)], &[grasp]);
        assert_eq!(on_time(&mut p, &mut io), Next::Until(2 * period));
        assert_eq!(p.world().state().object.attached, 1);
        assert_eq!(p.world().state().robots[0].held, 0);
        let q = p.world().state().robots.map(|r| r.q);
        let held = |p: &PlantNode| {
            p.world().state().robots[..2]
                .iter()
                .map(|r| r.held)
                .collect::<Vec<_>>()
        };
        // Robot 1's command missing: every arm held.
        feed(&mut p, &mut io, &[command(0, 1, 0.1)], &[]);
        on_time(&mut p, &mut io);
        assert_eq!(held(&p), [1, 1]);
        assert_eq!(p.world().state().robots.map(|r| r.q), q);
        assert_eq!(p.world().state().command_tick[..2], [NO_COMMAND; 2]);
        // Robot 1's command of tick 0 only: both move on tick 0, the newest they share.
        feed(&mut p, &mut io, &[command(1, 0, 0.1)], &[]);
        on_time(&mut p, &mut io);
        assert_eq!(held(&p), [0, 0]);
        assert_eq!(p.world().state().command_tick[..2], [0, 0]);
        // A tick apart, with only these two fresh: never paired, every arm held.
        p.rt.stale_ticks = 1;
        let q = p.world().state().robots.map(|r| r.q);
        feed(
            &mut p,
            &mut io,
            &[command(0, 3, 0.1), command(1, 2, 0.1)],
            &[],
        );
        on_time(&mut p, &mut io);
        assert_eq!(held(&p), [1, 1]);
        assert_eq!(p.world().state().robots.map(|r| r.q), q);
        // The same tick: they move together, and the state says which tick they moved on.
        feed(&mut p, &mut io, &[command(1, 3, 0.1)], &[]);
        on_time(&mut p, &mut io);
        let s = p.world().state();
        assert_eq!(held(&p), [0, 0]);
        assert_eq!(s.command_tick[..2], [3, 3]);
        assert_ne!(s.robots[0].q, q[0]);
        assert_ne!(s.robots[1].q, q[1]);
        // One arm's hold at the newest tick holds both.
        let mut hold = command(0, 5, 0.0);
        hold.hold = 1;
        feed(&mut p, &mut io, &[hold, command(1, 5, 0.1)], &[]);
        on_time(&mut p, &mut io);
        assert_eq!(held(&p), [1, 1]);
        p.stop(&mut io).unwrap();
        let Some(Owned::Timing(t)) = io.sent.iter().rev().nth(1) else {
            panic!("the timing, then the shutdown");
        };
        assert_eq!(t.held_ticks[..2], [3, 3], "ticks 1, 3 and 5");
    }

    #[test]
    fn realtime_measures_lateness_from_the_wake_and_latency_from_the_stamps() {
        let mut p = node(Mode::Realtime, false, false);
        let mut io = MemoryIo::at(10 * MS);
        p.start(&mut io).unwrap();
        let deadline = p.rt.deadlines.next();
        let (mut c0, mut c1) = (command(0, 0, 0.0), command(1, 0, 0.0));
        c0.header.stamp_ns = 10 * MS + 200_000;
        c1.header.stamp_ns = 10 * MS + 300_000;
        feed(&mut p, &mut io, &[c0, c1], &[]);
        io.now_ns = deadline + 400_000;
        let next = p.wake(woken(false, deadline + 250_000), &mut io).unwrap();
        assert_eq!(next, Next::Until(deadline + p.rt.period_ns));
        let s = states(&io);
        assert_eq!(s[1].lateness_us, 250.0);
        assert_eq!(&s[1].command_latency_us[..2], &[200.0, 300.0]);
        // From the deadline of state 0 (the start) to the wake that applied them.
        let stages = s[1].stage_us[0];
        assert_eq!(stages[Stage::FirstPass as usize], 200.0);
        assert_eq!(stages[Stage::Command as usize], 1_050.0);
        // A late command (its tick is gone) counts; the timing goes out at the stop.
        let mut stale = command(1, 0, 0.0);
        stale.header.tick = 0;
        io.now_ns = p.rt.deadlines.next();
        on_time(&mut p, &mut io);
        p.input(Msg::Command(&stale), &mut io).unwrap();
        p.stop(&mut io).unwrap();
        let Some(Owned::Timing(t)) = io.sent.iter().rev().nth(1) else {
            panic!("the timing, then the shutdown");
        };
        assert_eq!(t.ticks, 2);
        assert_eq!(t.lateness_us[2], 250.0);
        assert_eq!(t.latency_us[0], [200.0; 3]);
        assert_eq!(t.late_commands[..2], [0, 1]);
    }

    #[test]
    fn a_non_finite_command_is_never_integrated_and_its_fault_names_the_robot() {
        for mode in [Mode::Lockstep, Mode::Realtime] {
            let mut p = node(mode, false, false);
            let mut io = MemoryIo::at(0);
            p.start(&mut io).unwrap();
            let q = p.world().state().robots[1].q;
            let mut bad = command(1, 0, 0.1);
            bad.qdot[2] = f64::NAN;
            feed(&mut p, &mut io, &[command(0, 0, 0.1), bad], &[phase(0)]);
            io.now_ns = p.rt.deadlines.next();
            p.wake(woken(true, io.now_ns), &mut io).unwrap();
            let s = states(&io);
            assert_eq!(s.len(), 2, "{mode:?}");
            assert_eq!(s[1].robots[1].q, q, "{mode:?}: the NaN was integrated");
            assert_eq!(s[1].robots[1].held, 1);
            let faults: Vec<ProcessEvent> = io
                .events()
                .into_iter()
                .filter(|e| e.is(EventKind::Fault))
                .collect();
            assert_eq!(faults.len(), 1, "{mode:?}");
            assert_eq!(faults[0].code, 1);
            assert_eq!(faults[0].text(), "tick 0: robot 1 non-finite command, held");
        }
    }

    #[test]
    fn a_completed_phase_finishes_and_stop_rests_the_robots_then_timing_then_shutdown() {
        for mode in [Mode::Lockstep, Mode::Realtime] {
            let mut p = node(mode, false, false);
            let mut io = MemoryIo::at(0);
            p.start(&mut io).unwrap();
            io.now_ns = p.rt.deadlines.next();
            lockstep_tick(&mut p, &mut io, 0);
            let mut done = phase(1);
            done.completed = 1;
            feed(
                &mut p,
                &mut io,
                &[command(0, 1, 0.0), command(1, 1, 0.0)],
                &[done],
            );
            io.now_ns = p.rt.deadlines.next();
            assert_eq!(
                p.wake(woken(true, io.now_ns), &mut io).unwrap(),
                Next::Finish,
                "{mode:?}"
            );
            assert_eq!(p.tick(), 1, "{mode:?}: no step once completed");
            io.take();
            let q = p.world().state().robots.map(|r| r.q);
            p.stop(&mut io).unwrap();
            let sent = io.take();
            assert_eq!(sent.len(), 3);
            let Owned::State(rest) = sent[0] else {
                panic!("{mode:?}: the robots at rest first");
            };
            assert_eq!(rest.header.tick, 2, "{mode:?}: one step, every robot held");
            for (r, robot) in rest.robots[..2].iter().enumerate() {
                assert_eq!((robot.held, robot.qdot), (1, [0.0; 7]), "{mode:?}");
                assert_eq!(robot.q, q[r], "{mode:?}: no motion");
                assert_eq!(rest.command_tick[r], NO_COMMAND);
            }
            let Owned::Timing(t) = sent[1] else {
                panic!("{mode:?}: the timing");
            };
            assert_eq!(t.ticks, u64::from(mode == Mode::Realtime));
            let Owned::Event(e) = sent[2] else {
                panic!("{mode:?}: then the shutdown");
            };
            assert!(e.is(EventKind::Shutdown));
            assert_eq!((e.process_name(), e.header.tick), ("plant", 2));
        }
    }

    #[test]
    fn resume_starts_from_the_checkpoint_and_ends_at_max_ticks() {
        let mut p = node(Mode::Lockstep, true, true);
        assert!(p.spec().inputs.contains(&TopicId::Restore));
        let mut io = MemoryIo::at(0);
        assert!(matches!(p.start(&mut io), Err(PlantError::NoCheckpoint)));
        let mut checkpoint = *p.world().state();
        checkpoint.header.tick = p.max_ticks - 1;
        checkpoint.robots[0].q[3] += 0.25;
        io.offer(tandem_bus::RESTORE, checkpoint);
        p.start(&mut io).unwrap();
        let s = states(&io);
        assert_eq!(s[0].header.tick, p.max_ticks - 1);
        assert_eq!(s[0].robots[0].q, checkpoint.robots[0].q);
        // The logger counts as where the dead plant left it: the last state goes out.
        let last = p.max_ticks - 1;
        assert_eq!(lockstep_tick(&mut p, &mut io, last), Next::Finish);
        assert_eq!(states(&io).last().unwrap().header.tick, p.max_ticks);
    }

    #[test]
    fn a_realtime_tick_allocates_nothing_even_with_faults() {
        let mut p = node(Mode::Realtime, false, false);
        let mut io = MemoryIo::at(0);
        p.start(&mut io).unwrap();
        io.sent.reserve(1000);
        for k in 0..100 {
            // Robot 1's command is bad every other tick: a fault event each time.
            let mut c = [command(0, k, 0.01), command(1, k, 0.01)];
            if k % 2 == 1 {
                c[1].qdot[0] = f64::NAN;
            }
            let n = tandem_testkit::allocations_in(|| {
                feed(&mut p, &mut io, &c, &[phase(k)]);
                on_time(&mut p, &mut io);
            });
            // The first tick sends the first event (the in-memory ports count topics).
            assert!(k == 0 || n == 0, "tick {k}: {n} allocations");
        }
        assert!(io.events().len() >= 50);
    }
}
