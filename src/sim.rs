//! The single-process simulation: the run's own lockstep processes (the plant, each
//! controller, the coordinator) on the in-memory [`Executor`], so that `tandem sim` and a
//! lockstep run of `tandem launch` are the same code fed the same messages.

use tandem_controller::{ControllerError, ControllerNode};
use tandem_coordinator::CoordinatorNode;
use tandem_messages::topics::{
    Msg, COMMAND, COOP_REQUEST, COOP_VELOCITY, PHASE, PLANT_STATE, STATUS,
};
use tandem_messages::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, MissionPhase, PlantState, Role, Sizes,
};
pub use tandem_missions::summary::{ActionRecord, Final, GraspStress, RobotFinal, Summary};
use tandem_missions::{Mission, Outcome};
use tandem_plant::{PlantNode, PlantOptions};
use tandem_runtime::{ExecError, Executor, Mode, Owned, Topology};

/// A simulation that could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A controller of the mission cannot be built.
    #[error(transparent)]
    Controller(#[from] ControllerError),
    /// The plant's world cannot be built (a MuJoCo model MuJoCo refuses).
    #[error(transparent)]
    Plant(#[from] tandem_plant::PlantError),
    /// A process failed during the run.
    #[error(transparent)]
    Process(#[from] ExecError),
}

/// Everything that happened in one tick, for observers (recorders, tests).
pub struct Tick<'a> {
    /// State the tick started from.
    pub state: &'a PlantState,
    /// The phase the tick ran in.
    pub phase: &'a MissionPhase,
    /// Each robot's command of the tick.
    pub commands: &'a [Option<Command>],
    /// The cooperative answer, in cooperative ticks.
    pub coop: Option<&'a CoopVelocity>,
    /// The cooperation requests of the tick.
    pub requests: &'a [CoopRequest],
    /// Each controller's status.
    pub statuses: &'a [ControllerStatus],
    /// Outcome of every task of the unified list, from the statuses (the newest of each).
    pub outcomes: &'a [Outcome],
}

/// The in-process run of a mission.
pub struct Simulation {
    mission: Mission,
    executor: Executor<'static>,
    /// What a message must fit to count (garbage a process dropped does not).
    sizes: Sizes,
}

impl Simulation {
    /// A run of `mission` from its initial state.
    pub fn new(mission: Mission) -> Result<Self, SimError> {
        let topology = Topology::of(&mission);
        let mut executor = Executor::new(topology.clone(), Role::Plant);
        if topology.has_coordinator() {
            executor.add(CoordinatorNode::new(&mission, Mode::Lockstep));
        }
        for c in mission.controllers() {
            executor.add(ControllerNode::new(&mission, &c.name, Mode::Lockstep)?);
        }
        let options = PlantOptions {
            mode: Mode::Lockstep,
            resume: false,
            paced_by_logger: false,
            timed: false,
        };
        executor.add(PlantNode::new(&mission, options)?);
        Ok(Self {
            mission,
            executor,
            sizes: topology.sizes(),
        })
    }

    /// The mission.
    pub fn mission(&self) -> &Mission {
        &self.mission
    }

    /// Puts `f` on the wire between the processes (tests: garbage from a process of the
    /// run); see [`Executor::tamper`].
    pub fn tamper(&mut self, f: impl FnMut(&mut Owned) + 'static) {
        self.executor.tamper(f);
    }

    /// The executor's clock (ns): zero unless some process had to wait for a timeout,
    /// which a lockstep run without faults never does.
    pub fn waited_ns(&self) -> u64 {
        self.executor.now_ns()
    }

    /// Runs until the mission completes or its time is up; `observe` sees every message
    /// of the run, in the order it was sent.
    /// A message whose indexes do not fit the run (garbage a process dropped) is not part
    /// of the summary.
    pub fn run_messages(&mut self, mut observe: impl FnMut(Msg<'_>)) -> Result<Summary, SimError> {
        let mut latest = Latest::new(&self.mission);
        let sizes = self.sizes;
        self.executor.run(&mut |m| {
            if m.fits(&sizes).is_ok() {
                latest.see(m);
            }
            observe(m);
        })?;
        Ok(latest.summary(&self.mission))
    }

    /// Runs until the mission completes or its time is up; `observe` sees every tick the
    /// plant stepped with the controllers' commands (of messages that fit the run).
    pub fn run(&mut self, mut observe: impl FnMut(&Tick)) -> Result<Summary, SimError> {
        let mut ticks = Ticks::new(&self.mission);
        let sizes = self.sizes;
        self.run_messages(|m| {
            if m.fits(&sizes).is_ok() {
                ticks.see(m, &mut observe);
            }
        })
    }
}

/// The newest state, phase and status of each controller: what the summary is made of
/// (as the supervisor makes a run's).
struct Latest {
    state: Option<PlantState>,
    phase: Option<MissionPhase>,
    statuses: Vec<Option<ControllerStatus>>,
}

impl Latest {
    fn new(mission: &Mission) -> Self {
        Self {
            state: None,
            phase: None,
            statuses: vec![None; mission.controllers().len()],
        }
    }

    fn see(&mut self, m: Msg<'_>) {
        if let Some(s) = PLANT_STATE.payload(m) {
            self.state = Some(*s);
        } else if let Some(p) = PHASE.payload(m) {
            self.phase = Some(*p);
        } else if let Some(s) = STATUS.payload(m) {
            if let Some(slot) = self.statuses.get_mut(s.controller as usize) {
                *slot = Some(*s);
            }
        }
    }

    fn summary(&self, mission: &Mission) -> Summary {
        let state = self.state.unwrap_or_default();
        let phase = self.phase.unwrap_or_default();
        let statuses: Vec<ControllerStatus> = self.statuses.iter().flatten().copied().collect();
        Summary::from_messages(mission, &state, &phase, &statuses)
    }
}

/// The messages of one tick.
#[derive(Clone)]
struct Gathered {
    state: PlantState,
    phase: Option<MissionPhase>,
    commands: Vec<Option<Command>>,
    coop: Option<CoopVelocity>,
    requests: Vec<CoopRequest>,
    statuses: Vec<ControllerStatus>,
}

/// Gathers the run's messages into [`Tick`]s. A tick is complete once the plant stepped
/// it: its state's successor is out and is not the last one (the plant publishes its
/// last state, then one at rest, with no commands between them that it applied).
struct Ticks {
    /// The ticks whose states are out and not yet told, oldest first (at most two).
    open: Vec<Gathered>,
    /// A phase sent before the state of its tick (the phase owner's next phase).
    early: Option<MissionPhase>,
    phase: MissionPhase,
    outcomes: Vec<Outcome>,
    robots: usize,
}

impl Ticks {
    fn new(mission: &Mission) -> Self {
        Self {
            open: Vec::with_capacity(3),
            early: None,
            phase: MissionPhase::default(),
            outcomes: vec![Outcome::default(); mission.tasks.len()],
            robots: mission.robots.len(),
        }
    }

    fn tick_of(&mut self, tick: u64) -> Option<&mut Gathered> {
        self.open.iter_mut().find(|g| g.state.header.tick == tick)
    }

    fn see(&mut self, m: Msg<'_>, observe: &mut impl FnMut(&Tick)) {
        let tick = m.header().tick;
        if let Some(s) = PLANT_STATE.payload(m) {
            let g = self.gathered(s);
            self.open.push(g);
            if self.open.len() > 2 {
                let done = self.open.remove(0);
                self.tell(&done, observe);
            }
            return;
        }
        if let Some(p) = PHASE.payload(m) {
            match self.tick_of(tick) {
                Some(g) => g.phase = Some(*p),
                None => self.early = Some(*p),
            }
            return;
        }
        let Some(g) = self.tick_of(tick) else {
            return;
        };
        if let Some(c) = COMMAND.payload(m) {
            if let Some(slot) = g.commands.get_mut(c.robot as usize) {
                *slot = Some(*c);
            }
        } else if let Some(r) = COOP_REQUEST.payload(m) {
            g.requests.push(*r);
        } else if let Some(v) = COOP_VELOCITY.payload(m) {
            g.coop = Some(*v);
        } else if let Some(s) = STATUS.payload(m) {
            g.statuses.push(*s);
        }
    }

    fn gathered(&mut self, state: &PlantState) -> Gathered {
        let early = self.early.take();
        Gathered {
            state: *state,
            phase: early.filter(|p| p.header.tick == state.header.tick),
            commands: vec![None; self.robots],
            coop: None,
            requests: Vec::new(),
            statuses: Vec::new(),
        }
    }

    fn tell(&mut self, g: &Gathered, observe: &mut impl FnMut(&Tick)) {
        if let Some(p) = g.phase {
            self.phase = p;
        }
        for s in &g.statuses {
            for t in &s.tasks[..s.task_count as usize] {
                if let Some(o) = self.outcomes.get_mut(t.task as usize) {
                    *o = Outcome {
                        activation: t.activation,
                        error: t.error,
                        angle_error: t.angle_error,
                        reached: t.reached != 0,
                        reference: None,
                    };
                }
            }
        }
        observe(&Tick {
            state: &g.state,
            phase: &self.phase,
            commands: &g.commands,
            coop: g.coop.as_ref(),
            requests: &g.requests,
            statuses: &g.statuses,
            outcomes: &self.outcomes,
        });
    }
}
