//! The single-process simulation: plant, controllers and coordinator stepped in the order
//! the distributed stack uses, so that a lockstep run gives the same numbers.

use tandem_controller::AnyController;
use tandem_coordinator::Coordinator;
use tandem_messages::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, MissionPhase, PlantState,
};
use tandem_missions::phase::Sequencer;
pub use tandem_missions::summary::{ActionRecord, Final, GraspStress, RobotFinal, Summary};
use tandem_missions::{Mission, Outcome};
use tandem_plant::Plant;

/// Everything that happened in one tick, for observers (recorders, tests).
pub struct Tick<'a> {
    /// State the tick started from.
    pub state: &'a PlantState,
    pub phase: &'a MissionPhase,
    pub commands: &'a [Option<Command>],
    /// The cooperative answer, in cooperative ticks.
    pub coop: Option<&'a CoopVelocity>,
    pub requests: &'a [CoopRequest],
    /// Each controller's status.
    pub statuses: &'a [ControllerStatus],
    /// Outcome of every task of the unified list.
    pub outcomes: &'a [Outcome],
}

/// The in-process run of a mission.
pub struct Simulation {
    mission: Mission,
    plant: Plant,
    controllers: Vec<AnyController>,
    coordinator: Option<Coordinator>,
    sequencer: Sequencer,
    outcomes: Vec<Outcome>,
    statuses: Vec<ControllerStatus>,
    requests: Vec<CoopRequest>,
    scratch_requests: Vec<CoopRequest>,
    commands: Vec<Option<Command>>,
    scratch_commands: Vec<Command>,
    /// The last state before the robots were brought to rest (once the run ended).
    before_rest: Option<PlantState>,
}

impl Simulation {
    /// A run of `mission` from its initial state.
    pub fn new(mission: Mission) -> Result<Self, String> {
        let controllers = mission
            .controllers()
            .iter()
            .map(|spec| AnyController::new(&mission, spec))
            .collect::<Result<Vec<_>, _>>()?;
        let coordinator = mission
            .is_cooperative()
            .then(|| Coordinator::for_mission(&mission));
        let n_robots = mission.robots.len();
        Ok(Self {
            plant: Plant::new(&mission),
            sequencer: Sequencer::new(&mission),
            statuses: vec![ControllerStatus::default(); controllers.len()],
            controllers,
            coordinator,
            outcomes: vec![Outcome::default(); mission.tasks.len()],
            requests: Vec::with_capacity(n_robots),
            scratch_requests: Vec::with_capacity(n_robots),
            commands: vec![None; n_robots],
            scratch_commands: Vec::with_capacity(n_robots),
            before_rest: None,
            mission,
        })
    }

    pub fn mission(&self) -> &Mission {
        &self.mission
    }

    pub fn state(&self) -> &PlantState {
        self.plant.state()
    }

    /// The states no tick observed, as a recording ends: the last one the run reached and
    /// the robots at rest after it (the plant process publishes both); before the end,
    /// the current state.
    pub fn final_states(&self) -> impl Iterator<Item = &PlantState> {
        self.before_rest
            .iter()
            .chain(std::iter::once(self.plant.state()))
    }

    pub fn phase(&self) -> &MissionPhase {
        self.sequencer.phase()
    }

    pub fn completed(&self) -> bool {
        self.sequencer.completed()
    }

    /// One tick: phase, plant state, controllers (two passes around the coordinator in a
    /// cooperative action), mission phase update, plant integration.
    pub fn step(&mut self, mut observe: impl FnMut(&Tick)) {
        let mut phase = *self.sequencer.phase();
        // Stamped with the tick it applies to, as the phase owner process does (the
        // recording's log time of the phase).
        phase.header.tick = self.plant.state().header.tick;
        self.plant.follow(&phase);
        let state = *self.plant.state();
        let tick = state.header.tick;
        for c in &mut self.controllers {
            c.observe(&state, &phase);
            c.solve();
        }
        self.requests.clear();
        let mut coop = None;
        if self.controllers.iter().any(|c| c.cooperative()) {
            for c in &self.controllers {
                c.requests(&mut self.scratch_requests);
                self.requests.extend_from_slice(&self.scratch_requests);
            }
            let coordinator = self
                .coordinator
                .as_ref()
                .expect("cooperative mission has a coordinator");
            let answer = coordinator.step(tick, &self.requests);
            for c in &mut self.controllers {
                c.second_pass(&answer);
            }
            coop = Some(answer);
        }
        self.commands.iter_mut().for_each(|c| *c = None);
        for (k, c) in self.controllers.iter().enumerate() {
            c.commands(&mut self.scratch_commands);
            for cmd in &self.scratch_commands {
                self.commands[cmd.robot as usize] = Some(*cmd);
            }
            self.statuses[k] = c.status();
            c.for_each_outcome(|i, o| self.outcomes[i] = *o);
        }
        observe(&Tick {
            state: &state,
            phase: &phase,
            commands: &self.commands,
            coop: coop.as_ref(),
            requests: &self.requests,
            statuses: &self.statuses,
            outcomes: &self.outcomes,
        });
        self.sequencer.observe(tick, &self.outcomes);
        self.plant.step(&self.commands);
    }

    /// Runs until the mission completes or its time is up.
    pub fn run(&mut self, mut observe: impl FnMut(&Tick)) -> Summary {
        let max = self.mission.max_ticks();
        while !self.completed() && self.plant.state().header.tick < max {
            self.step(&mut observe);
        }
        // As the plant process ends every run: the robots brought to rest.
        self.before_rest = Some(*self.plant.state());
        self.plant.rest();
        self.summary()
    }

    /// The summary so far.
    pub fn summary(&self) -> Summary {
        Summary::from_messages(
            &self.mission,
            self.plant.state(),
            self.sequencer.phase(),
            &self.statuses,
        )
    }
}
