//! A compiled mission: its robots, tasks and actions, with the coordinator's and the fault
//! handling's parameters.

use tandem_tpik::{SolverParams, TaskSet, TransitionShape};

use crate::model::kinds::{Control, Scheme};
use crate::model::plant::PlantSettings;
use crate::model::robot::{Robot, World};
use crate::model::task::Task;

/// What ends an action: every listed part must hold.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Condition {
    /// Tasks whose goal must be reached.
    pub reached: Vec<usize>,
    /// Tasks whose activation must exceed `engaged_above`.
    pub engaged: Vec<usize>,
    /// Activation an `engaged` task must exceed (0.5 unless set).
    pub engaged_above: f64,
    /// Least time in the action (s).
    pub after_s: f64,
}

/// An action: the set of tasks it enables and when it ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Action {
    /// Its name (for the figures and the summary).
    pub name: String,
    /// The tasks of the unified list it enables (indices).
    pub tasks: TaskSet,
    /// Second pass with the coordinator's cooperative velocity (per-robot control).
    pub cooperative: bool,
    /// The object is grasped when this action starts.
    pub grasp: bool,
    /// Blend into this action.
    pub transition: TransitionShape,
    /// When the action ends and the next one starts.
    pub until: Condition,
}

/// Coordinator parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coordination {
    /// The cooperation scheme: ours, or the course code's.
    pub scheme: Scheme,
    /// Floor of every coordinator weight `mu_i = mu0 + |xref_i - xdot_nc_i|`.
    pub mu0: f64,
    /// The coordinator's grasp-stress feedback gain (1/s; 0 disables it).
    pub stress_gain: f64,
    /// Scale of the cooperative-velocity level (see `tasks::apply_cooperative_velocity`).
    pub constraint_scale: f64,
}

/// What `[coordination]` runs with where a key is unset: also the coordinator's own
/// defaults, so they are stated once.
impl Default for Coordination {
    fn default() -> Self {
        Self {
            scheme: Scheme::Tandem,
            mu0: 1e-3,
            stress_gain: 0.0,
            constraint_scale: 1.0,
        }
    }
}

/// How the stack reacts to faults (`[faults]`): every limit of docs/MATH.md, section Faults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultLimits {
    /// A command (at the plant) or a state (at a controller) older than this many ticks is
    /// stale: the plant holds the robot, the controller commands zero.
    pub stale_ticks: u64,
    /// Real time: a controller waits this many periods for the coordinator's answer, then
    /// holds the object still.
    pub coop_wait_ticks: u64,
    /// Lockstep: the plant steps without a silent robot's command after this long (s).
    pub lockstep_watchdog_s: f64,
    /// The supervisor gives up on a process restarted this often within `restart_window_s`.
    pub max_restarts: u64,
    /// The window (s) over which restarts are counted.
    pub restart_window_s: f64,
    /// Restart backoff: the first delay, doubled at each restart up to `backoff_max_s`.
    pub backoff_initial_s: f64,
    /// The longest restart delay (s).
    pub backoff_max_s: f64,
    /// The supervisor kills (and restarts) a process that published nothing this long while
    /// the run advanced: a hang.
    pub hang_timeout_s: f64,
    /// Across hosts: a host without the plant ends its part of the run when no state of
    /// the plant has crossed for this long (s) since the last one (the plant's host is gone).
    pub plant_host_timeout_s: f64,
}

impl Default for FaultLimits {
    fn default() -> Self {
        Self {
            stale_ticks: 5,
            coop_wait_ticks: 3,
            lockstep_watchdog_s: 2.0,
            max_restarts: 5,
            restart_window_s: 10.0,
            backoff_initial_s: 0.02,
            backoff_max_s: 2.0,
            hang_timeout_s: 1.0,
            plant_host_timeout_s: 10.0,
        }
    }
}

/// A controller: the robots it commands, in order, and the tasks of those robots.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerSpec {
    /// Position among the mission's controllers.
    pub index: usize,
    /// `central`, or the robot's name.
    pub name: String,
    /// The robots it commands (mission indices), in the order of its control vector.
    pub robots: Vec<usize>,
    /// Indices into the unified task list, in priority order.
    pub tasks: Vec<usize>,
    /// Total control variables.
    pub dof: usize,
}

/// A compiled mission.
#[derive(Clone, Debug, PartialEq)]
pub struct Mission {
    /// `mission.name`.
    pub name: String,
    /// The file it came from (for messages and for child processes).
    pub file: String,
    /// One central controller, or one per robot.
    pub control: Control,
    /// Control period (s).
    pub dt: f64,
    /// Simulated time after which the mission counts as not completed (s).
    pub max_time_s: f64,
    /// Duration of the blend between two actions (s).
    pub transition_s: f64,
    /// Real-time rate (Hz); defaults to `1 / dt`.
    pub rate_hz: f64,
    /// Regularization of the task-priority solver.
    pub solver: SolverParams,
    /// The static world.
    pub world: World,
    /// The robots, in the order of the plant state.
    pub robots: Vec<Robot>,
    /// The unified task list, in priority order.
    pub tasks: Vec<Task>,
    /// The actions, run in order.
    pub actions: Vec<Action>,
    /// The coordinator's parameters.
    pub coordination: Coordination,
    /// How the stack reacts to faults.
    pub faults: FaultLimits,
    /// The plant's engine and its physical parameters.
    pub plant: PlantSettings,
}

impl Mission {
    /// Index of the robot called `name`.
    pub fn robot_index(&self, name: &str) -> Option<usize> {
        self.robots.iter().position(|r| r.name == name)
    }

    /// Index of the task called `name`.
    pub fn task_index(&self, name: &str) -> Option<usize> {
        self.tasks.iter().position(|t| t.name == name)
    }

    /// The controllers: one central, or one per robot.
    pub fn controllers(&self) -> Vec<ControllerSpec> {
        let groups: Vec<(String, Vec<usize>)> = match self.control {
            Control::Central => vec![("central".into(), (0..self.robots.len()).collect())],
            Control::PerRobot => self
                .robots
                .iter()
                .enumerate()
                .map(|(i, r)| (r.name.clone(), vec![i]))
                .collect(),
        };
        groups
            .into_iter()
            .enumerate()
            .map(|(index, (name, robots))| {
                let tasks = (0..self.tasks.len())
                    .filter(|&t| self.tasks[t].robots().iter().all(|r| robots.contains(r)))
                    .collect();
                let dof = robots.iter().map(|&r| self.robots[r].model.dof()).sum();
                ControllerSpec {
                    index,
                    name,
                    robots,
                    tasks,
                    dof,
                }
            })
            .collect()
    }

    /// Whether any action is cooperative (the coordinator is needed).
    pub fn is_cooperative(&self) -> bool {
        self.actions.iter().any(|a| a.cooperative)
    }

    /// Ticks allowed before the mission counts as not completed.
    pub fn max_ticks(&self) -> u64 {
        (self.max_time_s / self.dt).ceil() as u64
    }

    /// The newest tick a message of the run can carry: the plant's state at its stop comes
    /// one step (every robot held) after its last tick, `max_ticks` at most, and the phase
    /// that answers that state is for the tick after it.
    pub fn last_tick(&self) -> u64 {
        self.max_ticks() + 2
    }
}
