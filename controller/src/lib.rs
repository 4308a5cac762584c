//! The controller step: one robot's (or a central) task hierarchy, solved every tick.
//!
//! Per tick: [`Controller::observe`] the plant state and mission phase, then either
//! [`Controller::solve`] (non-cooperative actions), or [`Controller::first_pass`], send the
//! [`Controller::requests`] to the coordinator, and [`Controller::second_pass`] with its
//! answer. The in-process simulation and the controller process call exactly these.

pub mod decide;
pub mod node;
pub mod process;

pub use node::{ControllerError, ControllerNode};

use nalgebra::{Const, SMatrix, SVector};
use tandem_messages::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, MissionPhase, PlantState, TaskStatus,
    MAX_TASKS,
};
use tandem_missions::lookahead::Lookahead;
use tandem_missions::phase::transition;
use tandem_missions::tasks::{apply_cooperative_velocity, cooperation_projector, object_twist};
use tandem_missions::view::{object_pose, set_object_pose};
use tandem_missions::{ControllerSpec, Kind, Mission, Outcome, Task, Twist, View};
use tandem_tpik::{ActionTransition, Solver, Stack};

/// A controller over `N` control variables.
#[derive(Clone, Debug)]
pub struct Controller<const N: usize> {
    spec: ControllerSpec,
    mission: Mission,
    /// This controller's tasks, in priority order, with their unified-list indices.
    tasks: Vec<(usize, Task)>,
    view: View<N>,
    stack: Stack<Const<N>>,
    transition: ActionTransition,
    outcomes: Vec<Outcome>,
    /// Each task's outcome the last tick it was active: its final errors.
    last_active: Vec<Option<Outcome>>,
    tick: u64,
    action: u32,
    cooperative: bool,
    ydot: SVector<f64, N>,
    /// The course scheme's phase timing (see `tandem_missions::lookahead`).
    lookahead: Option<Lookahead<N>>,
}

impl<const N: usize> Controller<N>
where
    Stack<Const<N>>: Solver<N>,
{
    /// The controller `spec` of `mission`. Panics if `spec.dof != N`.
    pub fn new(mission: &Mission, spec: &ControllerSpec) -> Self {
        assert_eq!(
            spec.dof, N,
            "controller `{}` has {} control variables",
            spec.name, spec.dof
        );
        let tasks: Vec<(usize, Task)> = spec
            .tasks
            .iter()
            .map(|&t| (t, mission.tasks[t].clone()))
            .collect();
        let phase = MissionPhase::default();
        Self {
            spec: spec.clone(),
            mission: mission.clone(),
            outcomes: vec![Outcome::default(); tasks.len()],
            last_active: vec![None; tasks.len()],
            tasks,
            view: View::new(mission, &spec.robots),
            stack: Solver::with_params(mission.solver),
            transition: transition(mission, &phase, 0),
            tick: 0,
            action: 0,
            cooperative: false,
            ydot: SVector::zeros(),
            lookahead: Lookahead::for_mission(mission, &spec.robots),
        }
    }

    /// Takes in the state and phase of a tick: kinematics, transitions, and at the grasp,
    /// each robot's tool-to-object transform.
    pub fn observe(&mut self, state: &PlantState, phase: &MissionPhase) {
        self.tick = state.header.tick;
        self.view.update(state);
        if phase.grasped != 0 && self.view.robots.iter().any(|r| r.tool_to_object.is_none()) {
            // At the grasp, the plant's formula on the same state; later (a restart), the
            // plant's own record of it.
            if state.object.attached != 0 {
                self.view.grasp_from(&state.object);
            } else {
                self.view.grasp(&object_pose(&state.object));
            }
            self.view.update(state);
        }
        self.transition = transition(&self.mission, phase, self.tick);
        self.action = phase.action;
        self.cooperative = self.mission.actions[phase.action as usize].cooperative;
    }

    /// Whether this tick needs the coordinator (a cooperative action).
    pub fn cooperative(&self) -> bool {
        self.cooperative
    }

    fn own_tasks(&mut self) {
        for (k, (index, task)) in self.tasks.iter().enumerate() {
            let factor = self.transition.factor(*index);
            self.outcomes[k] = task.apply(&self.view, factor, &mut self.stack);
            if self.outcomes[k].activation > 0.0 {
                self.last_active[k] = Some(self.outcomes[k]);
            }
        }
    }

    /// The whole hierarchy, then the minimum-velocity level: `ydot` of a non-cooperative
    /// tick (and the first pass of a cooperative one).
    pub fn solve(&mut self) -> SVector<f64, N> {
        self.stack.reset();
        self.own_tasks();
        self.ydot = self.stack.finish();
        if !self.cooperative {
            self.look_ahead();
        }
        self.ydot
    }

    /// Course scheme: each task's `reached` in the state this tick's command leads to.
    fn look_ahead(&mut self) {
        if let Some(l) = &mut self.lookahead {
            l.predict(&self.view, &self.ydot, &self.tasks, &mut self.outcomes);
        }
    }

    /// First pass of a cooperative tick: the non-cooperative `ydot`.
    pub fn first_pass(&mut self) -> SVector<f64, N> {
        self.solve()
    }

    /// One request per robot holding the object, from the first pass's `ydot`.
    pub fn requests(&self, out: &mut Vec<CoopRequest>) {
        out.clear();
        for rv in &self.view.robots {
            let (Some(o), Some(xdot)) = (&rv.object, object_twist(rv, &self.ydot)) else {
                continue;
            };
            let xref = self.reference_of(rv.robot).unwrap_or_else(Twist::zeros);
            let jo: SMatrix<f64, 6, 7> = o.jacobian.fixed_view::<6, 7>(0, rv.offset).into_owned();
            let h = cooperation_projector(
                &self.mission.coordination,
                &jo,
                self.mission.solver.threshold,
            );
            let mut req = CoopRequest {
                robot: rv.robot as u32,
                xdot_nc: xdot.into(),
                xref: xref.into(),
                ..CoopRequest::default()
            };
            req.header.tick = self.tick;
            for r in 0..6 {
                for c in 0..6 {
                    req.h[r][c] = h[(r, c)];
                }
            }
            let mut obj = tandem_messages::ObjectState::default();
            set_object_pose(&mut obj, &o.pose);
            req.object_position = obj.position;
            req.object_orientation = obj.orientation;
            out.push(req);
        }
    }

    /// The object-motion reference of `robot` this tick, from its active task.
    fn reference_of(&self, robot: usize) -> Option<Twist> {
        self.tasks
            .iter()
            .zip(&self.outcomes)
            .filter(|((_, t), o)| {
                t.robot == robot
                    && matches!(t.kind, Kind::ObjectMotion { .. })
                    && o.activation > 0.0
            })
            .find_map(|(_, o)| o.reference)
    }

    /// Second pass: the cooperative velocity on top, then the hierarchy. Without a valid
    /// answer from the coordinator the arms stand still (zero velocity): never the
    /// non-cooperative motion while grasping.
    pub fn second_pass(&mut self, coop: &CoopVelocity) -> SVector<f64, N> {
        if coop.valid == 0 {
            self.ydot = SVector::zeros();
            self.look_ahead();
            return self.ydot;
        }
        self.stack.reset();
        self.view.begin_second_pass();
        for rv in &self.view.robots {
            let xtilde = Twist::from(coop.xtilde[rv.robot]);
            apply_cooperative_velocity(
                &self.view,
                rv.robot,
                &xtilde,
                self.mission.coordination.constraint_scale,
                &mut self.stack,
            );
        }
        self.own_tasks();
        self.ydot = self.stack.finish();
        self.look_ahead();
        self.ydot
    }

    /// The commands for this tick, one per robot, from the last `ydot`.
    pub fn commands(&self, out: &mut Vec<Command>) {
        out.clear();
        for rv in &self.view.robots {
            let mut cmd = Command {
                robot: rv.robot as u32,
                ..Command::default()
            };
            cmd.header.tick = self.tick;
            for i in 0..7 {
                cmd.qdot[i] = self.ydot[rv.offset + i];
            }
            if rv.vehicle.is_some() {
                for i in 0..6 {
                    cmd.vehicle[i] = self.ydot[rv.offset + 7 + i];
                }
            }
            out.push(cmd);
        }
    }

    /// Every task's outcome this tick, with its unified-list index.
    pub fn outcomes(&self) -> impl Iterator<Item = (usize, &Outcome)> {
        self.tasks.iter().map(|(i, _)| *i).zip(&self.outcomes)
    }

    /// This tick's status message.
    pub fn status(&self) -> ControllerStatus {
        let mut s = ControllerStatus {
            controller: self.spec.index as u32,
            action: self.action,
            ..ControllerStatus::default()
        };
        s.header.tick = self.tick;
        for (k, (index, o)) in self.outcomes().enumerate().take(MAX_TASKS) {
            let last = self.last_active[k];
            s.tasks[k] = TaskStatus {
                task: index as u32,
                reached: u8::from(o.reached),
                activation: o.activation,
                error: o.error,
                angle_error: o.angle_error,
                last_active_error: last.map_or(0.0, |l| l.error),
                last_active_angle_error: last.map_or(0.0, |l| l.angle_error),
                was_active: u8::from(last.is_some()),
                ..TaskStatus::default()
            };
            s.task_count = k as u32 + 1;
        }
        s
    }

    /// The view (poses, Jacobians, grasp) of this tick.
    pub fn view(&self) -> &View<N> {
        &self.view
    }

    /// The last `ydot`.
    pub fn ydot(&self) -> &SVector<f64, N> {
        &self.ydot
    }

    /// The spec this controller was built from.
    pub fn spec(&self) -> &ControllerSpec {
        &self.spec
    }
}

/// A controller of any supported size: one arm (7), a UVMS (13) or two arms (14).
#[derive(Clone, Debug)]
pub enum AnyController {
    // Boxed: the sizes differ by kilobytes (fixed-size matrices inside).
    Arm(Box<Controller<7>>),
    Uvms(Box<Controller<13>>),
    Pair(Box<Controller<14>>),
}

macro_rules! each {
    ($self:expr, $c:ident => $e:expr) => {
        match $self {
            AnyController::Arm($c) => $e,
            AnyController::Uvms($c) => $e,
            AnyController::Pair($c) => $e,
        }
    };
}

impl AnyController {
    /// The controller for `spec`, or an error naming an unsupported size.
    pub fn new(mission: &Mission, spec: &ControllerSpec) -> Result<Self, String> {
        match spec.dof {
            7 => Ok(Self::Arm(Box::new(Controller::new(mission, spec)))),
            13 => Ok(Self::Uvms(Box::new(Controller::new(mission, spec)))),
            14 => Ok(Self::Pair(Box::new(Controller::new(mission, spec)))),
            n => Err(format!(
                "controller `{}` would have {n} control variables; supported: 7 (one arm), 13 (a UVMS), 14 (two arms)",
                spec.name
            )),
        }
    }

    pub fn observe(&mut self, state: &PlantState, phase: &MissionPhase) {
        each!(self, c => c.observe(state, phase))
    }

    pub fn cooperative(&self) -> bool {
        each!(self, c => c.cooperative())
    }

    /// Non-cooperative tick, or first pass.
    pub fn solve(&mut self) {
        each!(self, c => { c.solve(); })
    }

    pub fn requests(&self, out: &mut Vec<CoopRequest>) {
        each!(self, c => c.requests(out))
    }

    pub fn second_pass(&mut self, coop: &CoopVelocity) {
        each!(self, c => { c.second_pass(coop); })
    }

    pub fn commands(&self, out: &mut Vec<Command>) {
        each!(self, c => c.commands(out))
    }

    pub fn status(&self) -> ControllerStatus {
        each!(self, c => c.status())
    }

    /// Calls `f(unified index, outcome)` for every task.
    pub fn for_each_outcome(&self, mut f: impl FnMut(usize, &Outcome)) {
        each!(self, c => for (i, o) in c.outcomes() { f(i, o) })
    }

    pub fn spec(&self) -> &ControllerSpec {
        each!(self, c => c.spec())
    }
}
