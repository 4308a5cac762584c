//! The single-process simulation: plant, controllers and coordinator stepped in the order
//! the distributed stack uses, so that a lockstep run gives the same numbers.

use serde::Serialize;
use tandem_controller::AnyController;
use tandem_coordinator::Coordinator;
use tandem_messages::{Command, CoopRequest, CoopVelocity, MissionPhase, PlantState};
use tandem_missions::phase::Sequencer;
use tandem_missions::{Kind, Mission, Outcome, TaskKind};
use tandem_plant::Plant;

/// One action of the run, as it happened.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ActionRecord {
    pub name: String,
    pub start_s: f64,
}

/// Final errors of one robot.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RobotFinal {
    pub robot: String,
    /// Task whose goal these errors are measured against (the robot's last tool task).
    pub task: Option<String>,
    pub tool_position_error_m: Option<f64>,
    pub tool_orientation_error_rad: Option<f64>,
}

/// Final errors of the run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Final {
    pub robots: Vec<RobotFinal>,
    /// Distance of the object to the goal of the last object-motion task.
    pub object_position_error_m: Option<f64>,
}

/// Largest grasp stress seen.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct GraspStress {
    pub max_position_m: f64,
    pub max_angle_rad: f64,
}

/// What `tandem sim --summary-json` writes.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    pub mission: String,
    pub completed: bool,
    pub sim_time_s: f64,
    pub ticks: u64,
    pub actions: Vec<ActionRecord>,
    #[serde(rename = "final")]
    pub final_: Final,
    pub max_joint_limit_violation_rad: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasp_stress: Option<GraspStress>,
}

/// Everything that happened in one tick, for observers (recorders, tests).
pub struct Tick<'a> {
    /// State the tick started from.
    pub state: &'a PlantState,
    pub phase: &'a MissionPhase,
    pub commands: &'a [Option<Command>],
    /// The cooperative answer, in cooperative ticks.
    pub coop: Option<&'a CoopVelocity>,
    pub requests: &'a [CoopRequest],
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
    last_active: Vec<Option<Outcome>>,
    requests: Vec<CoopRequest>,
    scratch_requests: Vec<CoopRequest>,
    commands: Vec<Option<Command>>,
    scratch_commands: Vec<Command>,
    actions: Vec<ActionRecord>,
    max_violation: f64,
    stress: GraspStress,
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
        let n_tasks = mission.tasks.len();
        let n_robots = mission.robots.len();
        Ok(Self {
            plant: Plant::new(&mission),
            sequencer: Sequencer::new(&mission),
            actions: vec![ActionRecord {
                name: mission.actions[0].name.clone(),
                start_s: 0.0,
            }],
            controllers,
            coordinator,
            outcomes: vec![Outcome::default(); n_tasks],
            last_active: vec![None; n_tasks],
            requests: Vec::with_capacity(n_robots),
            scratch_requests: Vec::with_capacity(n_robots),
            commands: vec![None; n_robots],
            scratch_commands: Vec::with_capacity(n_robots),
            max_violation: 0.0,
            stress: GraspStress::default(),
            mission,
        })
    }

    pub fn mission(&self) -> &Mission {
        &self.mission
    }

    pub fn state(&self) -> &PlantState {
        self.plant.state()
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
        let phase = *self.sequencer.phase();
        self.plant.follow(&phase);
        let state = *self.plant.state();
        let tick = state.header.tick;
        for c in &mut self.controllers {
            c.observe(&state, &phase);
            c.solve();
        }
        let mut coop = None;
        if self.controllers.iter().any(|c| c.cooperative()) {
            self.requests.clear();
            for c in &self.controllers {
                c.requests(&mut self.scratch_requests);
                self.requests.extend_from_slice(&self.scratch_requests);
            }
            let answer = self
                .coordinator
                .as_ref()
                .expect("cooperative mission has a coordinator")
                .step(tick, &self.requests);
            for c in &mut self.controllers {
                c.second_pass(&answer);
            }
            coop = Some(answer);
        } else {
            self.requests.clear();
        }
        self.commands.iter_mut().for_each(|c| *c = None);
        for c in &self.controllers {
            c.commands(&mut self.scratch_commands);
            for cmd in &self.scratch_commands {
                self.commands[cmd.robot as usize] = Some(*cmd);
            }
        }
        for c in &self.controllers {
            c.for_each_outcome(|i, o| self.outcomes[i] = *o);
        }
        for (i, o) in self.outcomes.iter().enumerate() {
            if o.activation > 0.0 {
                self.last_active[i] = Some(*o);
            }
        }
        observe(&Tick {
            state: &state,
            phase: &phase,
            commands: &self.commands,
            coop: coop.as_ref(),
            requests: &self.requests,
            outcomes: &self.outcomes,
        });
        if self.sequencer.observe(tick, &self.outcomes) {
            let p = self.sequencer.phase();
            self.actions.push(ActionRecord {
                name: self.mission.actions[p.action as usize].name.clone(),
                start_s: p.switch_tick as f64 * self.mission.dt,
            });
        }
        self.plant.step(&self.commands);
        self.track(&state);
    }

    fn track(&mut self, before: &PlantState) {
        let after = self.plant.state();
        for s in [before, after] {
            for (i, r) in self.mission.robots.iter().enumerate() {
                let (qmin, qmax) = r.model.joint_limits();
                for j in 0..7 {
                    let q = s.robots[i].q[j];
                    self.max_violation = self.max_violation.max(qmin[j] - q).max(q - qmax[j]);
                }
            }
        }
        let o = &after.object;
        self.stress.max_position_m = self.stress.max_position_m.max(o.stress_position_m);
        self.stress.max_angle_rad = self.stress.max_angle_rad.max(o.stress_angle_rad);
    }

    /// Runs until the mission completes or its time is up.
    pub fn run(&mut self, mut observe: impl FnMut(&Tick)) -> Summary {
        let max = self.mission.max_ticks();
        while !self.completed() && self.plant.state().header.tick < max {
            self.step(&mut observe);
        }
        self.summary()
    }

    /// The summary so far.
    pub fn summary(&self) -> Summary {
        let m = &self.mission;
        let latest = |pred: &dyn Fn(&tandem_missions::Task) -> bool| -> Option<usize> {
            // The task of the latest action that has one.
            m.actions.iter().rev().find_map(|a| {
                (0..m.tasks.len()).find(|&t| a.tasks.contains(t) && pred(&m.tasks[t]))
            })
        };
        let robots = m
            .robots
            .iter()
            .enumerate()
            .map(|(r, robot)| {
                let of = |kinds: [TaskKind; 2]| {
                    latest(&|t| t.robot == r && kinds.contains(&t.kind_name))
                };
                let position = of([TaskKind::ToolPose, TaskKind::ToolPosition]);
                let orientation = of([TaskKind::ToolPose, TaskKind::ToolOrientation]);
                RobotFinal {
                    robot: robot.name.clone(),
                    task: position.or(orientation).map(|t| m.tasks[t].name.clone()),
                    tool_position_error_m: position
                        .and_then(|t| self.last_active[t])
                        .map(|o| o.error),
                    tool_orientation_error_rad: orientation
                        .and_then(|t| self.last_active[t])
                        .map(|o| o.angle_error),
                }
            })
            .collect();
        let object_task = latest(&|t| matches!(t.kind, Kind::ObjectMotion { .. }));
        let grasps = m.actions.iter().any(|a| a.grasp);
        Summary {
            mission: m.name.clone(),
            completed: self.completed(),
            sim_time_s: self.plant.state().time_s,
            ticks: self.plant.state().header.tick,
            actions: self.actions.clone(),
            final_: Final {
                robots,
                object_position_error_m: object_task
                    .and_then(|t| self.last_active[t])
                    .map(|o| o.error),
            },
            max_joint_limit_violation_rad: self.max_violation.max(0.0),
            grasp_stress: grasps.then_some(self.stress),
        }
    }
}
