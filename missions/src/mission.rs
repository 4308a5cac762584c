//! A mission, compiled from its config: every name resolved, every number checked.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;

use nalgebra::{Isometry3, SVector, Translation3, UnitQuaternion, Vector3};
use tandem_robots::frames::rpy_rotation;
use tandem_robots::panda::{Panda, PANDA_START_Q};
use tandem_robots::uvms::{Uvms, VehiclePose};
use tandem_robots::ROBUST_START_Q;
use tandem_tpik::{SolverParams, TaskSet, TransitionShape};
use toml::Spanned;

pub use crate::config::{Control, ModelName, SaturationNorm, Scheme, TaskKind};
use crate::config::{
    RawCondition, RawConfig, RawCoordination, RawFaults, RawMission, RawPose, RawRobot, RawSolver,
    RawTask, RawWorld, Shape,
};
use crate::error::{ConfigError, Source};
use crate::overrides::apply_overrides;
use crate::tasks::{HeadingTarget, Kind, PosePart, Task, Tolerance};

/// A robot model with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RobotModel {
    /// A Franka Panda on its base, with its tool (7 joints).
    Panda(Panda),
    /// The underwater vehicle with the Robust arm (7 joints, 6 vehicle velocities).
    Uvms(Uvms),
}

impl RobotModel {
    /// Control variables of this robot: 7 for an arm, 13 for the UVMS.
    pub fn dof(&self) -> usize {
        match self {
            RobotModel::Panda(_) => 7,
            RobotModel::Uvms(_) => 13,
        }
    }

    /// Joint limits `(q_min, q_max)`.
    pub fn joint_limits(&self) -> (SVector<f64, 7>, SVector<f64, 7>) {
        match self {
            RobotModel::Panda(p) => (p.q_min, p.q_max),
            RobotModel::Uvms(u) => (u.arm.q_min, u.arm.q_max),
        }
    }

    /// Joint velocity limits, where the model has them.
    pub fn joint_velocity_limits(&self) -> Option<SVector<f64, 7>> {
        match self {
            RobotModel::Panda(p) => Some(p.qdot_max),
            RobotModel::Uvms(_) => None,
        }
    }
}

/// One robot of the mission.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// Its unique name (tasks, controllers and topics refer to it).
    pub name: String,
    /// The model with its base and tool.
    pub model: RobotModel,
    /// Initial joint positions.
    pub q0: SVector<f64, 7>,
    /// Initial vehicle pose (UVMS only).
    pub vehicle0: Option<VehiclePose>,
}

/// The carried object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectSpec {
    /// Initial pose of the object centre.
    pub pose: Isometry3<f64>,
    /// Length along the object's x axis (m).
    pub length: f64,
}

/// The static world.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    /// Height of the table the Pandas stand on (end-effector altitude is above it).
    pub table_z: f64,
    /// Depth of the flat seabed (vehicle altitude is above it).
    pub seabed_z: f64,
    /// Position of the nodule the UVMS reaches for (world, m).
    pub nodule: Option<Vector3<f64>>,
    /// The object the arms carry, if any.
    pub object: Option<ObjectSpec>,
}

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
}

/// A config file's name (as errors give it) and its text; an unreadable file is a config
/// error naming it.
pub(crate) fn read_config(path: &Path) -> Result<(String, String), ConfigError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
        file: name.clone(),
        line: 0,
        column: 0,
        key: String::new(),
        message: format!("cannot read: {e}"),
    })?;
    Ok((name, text))
}

impl Mission {
    /// Reads and compiles a mission file, with `key=value` overrides (`--set`).
    pub fn load(path: impl AsRef<Path>, overrides: &[String]) -> Result<Mission, ConfigError> {
        let (name, text) = read_config(path.as_ref())?;
        Self::parse(&text, &name, overrides)
    }

    /// Compiles mission `text` (named `file` in errors), with `key=value` overrides.
    pub fn parse(text: &str, file: &str, overrides: &[String]) -> Result<Mission, ConfigError> {
        let text = apply_overrides(text, file, overrides)?;
        let src = Source {
            name: file,
            text: &text,
        };
        let raw: RawConfig = toml::from_str(&text).map_err(|e| src.toml_error(&e))?;
        compile(raw, src)
    }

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
}

fn finite_positive(src: Source, v: &Spanned<f64>, key: &str) -> Result<f64, ConfigError> {
    let x = *v.get_ref();
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(src.error(
            v.span(),
            key,
            format!("expected a finite number > 0, found {x}"),
        ))
    }
}

fn finite<const K: usize>(
    src: Source,
    v: &Spanned<[f64; K]>,
    key: &str,
) -> Result<[f64; K], ConfigError> {
    let x = *v.get_ref();
    match x.iter().position(|c| !c.is_finite()) {
        None => Ok(x),
        Some(i) => Err(src.error(
            v.span(),
            key,
            format!("expected finite numbers, element {i} is {}", x[i]),
        )),
    }
}

/// A start pose: every joint finite and inside the model's limits.
fn start_pose(
    src: Source,
    q: &Spanned<[Spanned<f64>; 7]>,
    model: &RobotModel,
    key: &str,
) -> Result<[f64; 7], ConfigError> {
    let (lo, hi) = model.joint_limits();
    let mut out = [0.0; 7];
    for (j, v) in q.get_ref().iter().enumerate() {
        let x = *v.get_ref();
        if !(x.is_finite() && lo[j] <= x && x <= hi[j]) {
            return Err(src.error(
                v.span(),
                key,
                format!(
                    "joint {} is {x} rad, outside its limits [{}, {}]",
                    j + 1,
                    lo[j],
                    hi[j]
                ),
            ));
        }
        out[j] = x;
    }
    Ok(out)
}

/// A vehicle start pose: finite, and pitch away from the singularity of the ZYX rate map.
fn vehicle_start(src: Source, v: &Spanned<[f64; 6]>, key: &str) -> Result<[f64; 6], ConfigError> {
    let eta = finite(src, v, key)?;
    let limit = std::f64::consts::FRAC_PI_2;
    if eta[4].abs() >= limit {
        return Err(src.error(
            v.span(),
            key,
            format!(
                "pitch (element 4) is {} rad: expected |pitch| < pi/2 (the attitude is singular there)",
                eta[4]
            ),
        ));
    }
    Ok(eta)
}

fn finite_or(
    src: Source,
    v: &Option<Spanned<f64>>,
    key: &str,
    default: f64,
) -> Result<f64, ConfigError> {
    match v {
        None => Ok(default),
        Some(s) if s.get_ref().is_finite() => Ok(*s.get_ref()),
        Some(s) => Err(src.error(
            s.span(),
            key,
            format!("expected a finite number, found {}", s.get_ref()),
        )),
    }
}

fn non_negative_or(
    src: Source,
    v: &Option<Spanned<f64>>,
    key: &str,
    default: f64,
) -> Result<f64, ConfigError> {
    let x = finite_or(src, v, key, default)?;
    if x < 0.0 {
        let span = v.as_ref().map(|s| s.span()).unwrap_or(0..0);
        return Err(src.error(span, key, format!("expected a number >= 0, found {x}")));
    }
    Ok(x)
}

fn compile_faults(f: &RawFaults, src: Source) -> Result<FaultLimits, ConfigError> {
    let d = FaultLimits::default();
    let count = |v: &Option<Spanned<u64>>, key: &str, default: u64| match v {
        None => Ok(default),
        Some(s) if *s.get_ref() >= 1 => Ok(*s.get_ref()),
        Some(s) => Err(src.error(s.span(), key, "expected an integer >= 1, found 0")),
    };
    let seconds = |v: &Option<Spanned<f64>>, key: &str, default: f64| match v {
        None => Ok(default),
        Some(s) => finite_positive(src, s, key),
    };
    let limits = FaultLimits {
        stale_ticks: count(&f.stale_ticks, "faults.stale_ticks", d.stale_ticks)?,
        coop_wait_ticks: count(
            &f.coop_wait_ticks,
            "faults.coop_wait_ticks",
            d.coop_wait_ticks,
        )?,
        lockstep_watchdog_s: seconds(
            &f.lockstep_watchdog_s,
            "faults.lockstep_watchdog_s",
            d.lockstep_watchdog_s,
        )?,
        max_restarts: count(&f.max_restarts, "faults.max_restarts", d.max_restarts)?,
        restart_window_s: seconds(
            &f.restart_window_s,
            "faults.restart_window_s",
            d.restart_window_s,
        )?,
        backoff_initial_s: seconds(
            &f.backoff_initial_s,
            "faults.backoff_initial_s",
            d.backoff_initial_s,
        )?,
        backoff_max_s: seconds(&f.backoff_max_s, "faults.backoff_max_s", d.backoff_max_s)?,
        hang_timeout_s: seconds(&f.hang_timeout_s, "faults.hang_timeout_s", d.hang_timeout_s)?,
    };
    if limits.backoff_max_s < limits.backoff_initial_s {
        let span = f.backoff_max_s.as_ref().map_or(0..0, |s| s.span());
        return Err(src.error(
            span,
            "faults.backoff_max_s",
            format!(
                "expected at least faults.backoff_initial_s ({} s), found {} s",
                limits.backoff_initial_s, limits.backoff_max_s
            ),
        ));
    }
    Ok(limits)
}

fn pose(src: Source, p: &RawPose, key: &str) -> Result<Isometry3<f64>, ConfigError> {
    let xyz = finite(src, &p.xyz, &format!("{key}.xyz"))?;
    let rpy = match &p.rpy {
        Some(r) => finite(src, r, &format!("{key}.rpy"))?,
        None => [0.0; 3],
    };
    let mut rotation = rpy_rotation(&Vector3::from(rpy));
    if let Some(then) = &p.then_rpy {
        let then = finite(src, then, &format!("{key}.then_rpy"))?;
        rotation *= rpy_rotation(&Vector3::from(then));
    }
    Ok(Isometry3::from_parts(
        Translation3::from(Vector3::from(xyz)),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// The timing of `[mission]`: `(dt, max_time_s, transition_s, rate_hz)`, all in seconds
/// but the rate (Hz, `1 / dt` unless given).
fn compile_timing(m: &RawMission, src: Source) -> Result<(f64, f64, f64, f64), ConfigError> {
    let dt = finite_positive(src, &m.dt, "mission.dt")?;
    let max_time_s = finite_positive(src, &m.max_time_s, "mission.max_time_s")?;
    let transition_s = match &m.transition_s {
        Some(t) => finite_positive(src, t, "mission.transition_s")?,
        None => 2.0,
    };
    let rate_hz = match &m.rate_hz {
        Some(r) => finite_positive(src, r, "mission.rate_hz")?,
        None => 1.0 / dt,
    };
    Ok((dt, max_time_s, transition_s, rate_hz))
}

/// `[mission.solver]`: every parameter `>= 0`, the solver's defaults where unset.
fn compile_solver(s: &RawSolver, src: Source) -> Result<SolverParams, ConfigError> {
    let defaults = SolverParams::default();
    Ok(SolverParams {
        lambda: non_negative_or(src, &s.lambda, "mission.solver.lambda", defaults.lambda)?,
        threshold: non_negative_or(
            src,
            &s.threshold,
            "mission.solver.threshold",
            defaults.threshold,
        )?,
        eta: non_negative_or(src, &s.eta, "mission.solver.eta", defaults.eta)?,
    })
}

/// `[world]`: heights, the nodule and the carried object.
fn compile_world(w: &RawWorld, src: Source) -> Result<World, ConfigError> {
    let object = match &w.object {
        Some(o) => {
            let o = o.get_ref();
            let centre = finite(src, &o.centre, "world.object.centre")?;
            let rpy = match &o.rpy {
                Some(r) => finite(src, r, "world.object.rpy")?,
                None => [0.0; 3],
            };
            Some(ObjectSpec {
                pose: Isometry3::from_parts(
                    Translation3::from(Vector3::from(centre)),
                    UnitQuaternion::from_rotation_matrix(&rpy_rotation(&Vector3::from(rpy))),
                ),
                length: finite_positive(src, &o.length, "world.object.length")?,
            })
        }
        None => None,
    };
    Ok(World {
        table_z: finite_or(src, &w.table_z, "world.table_z", 0.0)?,
        seabed_z: finite_or(src, &w.seabed_z, "world.seabed_z", 0.0)?,
        nodule: match &w.nodule {
            Some(n) => Some(Vector3::from(finite(src, n, "world.nodule")?)),
            None => None,
        },
        object,
    })
}

/// `[[robots]]`: at least one, names unique, at most `MAX_ROBOTS`.
fn compile_robots(raw: &[Spanned<RawRobot>], src: Source) -> Result<Vec<Robot>, ConfigError> {
    if raw.is_empty() {
        return Err(src.error(0..0, "robots", "a mission needs at least one robot"));
    }
    let mut robots: Vec<Robot> = Vec::new();
    for r in raw {
        let name = r.get_ref().name.get_ref();
        if robots.iter().any(|x| &x.name == name) {
            return Err(src.error(
                r.get_ref().name.span(),
                format!("robots.{name}"),
                format!("robot name `{name}` is used twice"),
            ));
        }
        robots.push(compile_robot(r, src)?);
    }
    if robots.len() > tandem_messages::MAX_ROBOTS {
        return Err(src.error(
            0..0,
            "robots",
            format!("at most {} robots", tandem_messages::MAX_ROBOTS),
        ));
    }
    Ok(robots)
}

/// One robot: its model (a Panda with base and tool, or a UVMS with its vehicle start
/// pose) and its start joint positions (the model's default unless given).
fn compile_robot(r: &Spanned<RawRobot>, src: Source) -> Result<Robot, ConfigError> {
    let span = r.span();
    let r = r.get_ref();
    let name = r.name.get_ref().clone();
    let key = format!("robots.{name}");
    let base = match &r.base {
        Some(b) => pose(src, b.get_ref(), &format!("{key}.base"))?,
        None => Isometry3::identity(),
    };
    let (model, q0, vehicle0) = match r.model.get_ref() {
        ModelName::Panda => {
            if let Some(v) = &r.vehicle0 {
                return Err(src.error(
                    v.span(),
                    format!("{key}.vehicle0"),
                    "a panda has no vehicle",
                ));
            }
            let mut panda = Panda::default().with_base(base);
            if let Some(t) = &r.tool {
                panda = panda.with_tool(pose(src, t.get_ref(), &format!("{key}.tool"))?);
            }
            (RobotModel::Panda(panda), PANDA_START_Q, None)
        }
        ModelName::Uvms => {
            if let Some(t) = r.tool.as_ref().or(r.base.as_ref()) {
                return Err(src.error(
                    t.span(),
                    &key,
                    "a uvms has a fixed tool and no base: remove `tool`/`base`",
                ));
            }
            let vehicle = match &r.vehicle0 {
                Some(v) => vehicle_start(src, v, &format!("{key}.vehicle0"))?,
                None => {
                    return Err(src.error(
                        span,
                        &key,
                        "a uvms needs `vehicle0 = [x, y, z, roll, pitch, yaw]`",
                    ))
                }
            };
            (
                RobotModel::Uvms(Uvms::default()),
                ROBUST_START_Q,
                Some(VehiclePose::from_eta(vehicle)),
            )
        }
    };
    let q0 = match &r.q0 {
        Some(q) => start_pose(src, q, &model, &format!("{key}.q0"))?,
        None => q0,
    };
    Ok(Robot {
        name,
        model,
        q0: SVector::from(q0),
        vehicle0,
    })
}

/// `[goals]`: named poses the tasks refer to.
fn compile_goals(
    raw: &BTreeMap<String, Spanned<RawPose>>,
    src: Source,
) -> Result<BTreeMap<String, Isometry3<f64>>, ConfigError> {
    let mut goals = BTreeMap::new();
    for (name, g) in raw {
        goals.insert(
            name.clone(),
            pose(src, g.get_ref(), &format!("goals.{name}"))?,
        );
    }
    Ok(goals)
}

/// `[[tasks]]`, in priority order: at most `TaskSet::CAPACITY`, names unique.
fn compile_tasks(
    raw: &RawConfig,
    src: Source,
    robots: &[Robot],
    goals: &BTreeMap<String, Isometry3<f64>>,
    world: &World,
) -> Result<Vec<Task>, ConfigError> {
    if raw.tasks.len() > TaskSet::CAPACITY {
        return Err(src.error(
            0..0,
            "tasks",
            format!("at most {} tasks", TaskSet::CAPACITY),
        ));
    }
    let mut tasks: Vec<Task> = Vec::new();
    for t in &raw.tasks {
        let task = compile_task(src, t, robots, goals, world, raw.mission.control)?;
        if tasks.iter().any(|x| x.name == task.name) {
            return Err(src.error(
                t.get_ref().name.span(),
                "tasks",
                format!("task name `{}` is used twice", task.name),
            ));
        }
        tasks.push(task);
    }
    Ok(tasks)
}

/// Index of the task `name` in the unified list, or an error at `key` listing the tasks.
fn task_index(
    src: Source,
    tasks: &[Task],
    name: &Spanned<String>,
    key: &str,
) -> Result<usize, ConfigError> {
    tasks
        .iter()
        .position(|t| &t.name == name.get_ref())
        .ok_or_else(|| {
            src.error(
                name.span(),
                key,
                format!(
                    "no task named `{}` in the unified list (tasks are: {})",
                    name.get_ref(),
                    tasks
                        .iter()
                        .map(|t| t.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })
}

/// `[[actions]]`: at least one, at most `MAX_ACTIONS`; while the object is held with
/// per-robot control every action is cooperative.
fn compile_actions(
    raw: &RawConfig,
    src: Source,
    tasks: &[Task],
    world: &World,
) -> Result<Vec<Action>, ConfigError> {
    if raw.actions.is_empty() {
        return Err(src.error(0..0, "actions", "a mission needs at least one action"));
    }
    if raw.actions.len() > tandem_messages::MAX_ACTIONS {
        return Err(src.error(
            0..0,
            "actions",
            format!("at most {} actions", tandem_messages::MAX_ACTIONS),
        ));
    }
    let control = raw.mission.control;
    let mut actions: Vec<Action> = Vec::new();
    for a in &raw.actions {
        let a = a.get_ref();
        let key = format!("actions.{}", a.name.get_ref());
        let mut set = TaskSet::empty();
        for t in &a.tasks {
            set.insert(task_index(src, tasks, t, &format!("{key}.tasks"))?);
        }
        if a.cooperative && control != Control::PerRobot {
            return Err(src.error(
                a.name.span(),
                &key,
                "a cooperative action needs `mission.control = \"per_robot\"`",
            ));
        }
        let holding = a.grasp || actions.iter().any(|x| x.grasp);
        if holding && control == Control::PerRobot && !a.cooperative {
            return Err(src.error(
                a.name.span(),
                &key,
                "the arms hold the object in this action: with per-robot control it must be `cooperative = true` \
                 (never non-cooperative motion while grasping)",
            ));
        }
        if (a.cooperative || a.grasp) && world.object.is_none() {
            return Err(src.error(a.name.span(), &key, "grasping needs `[world.object]`"));
        }
        actions.push(Action {
            name: a.name.get_ref().clone(),
            tasks: set,
            cooperative: a.cooperative,
            grasp: a.grasp,
            transition: match a.transition {
                Some(Shape::Binary) => TransitionShape::Binary,
                _ => TransitionShape::Smooth,
            },
            until: compile_condition(src, tasks, a.until.as_ref(), &key)?,
        });
    }
    Ok(actions)
}

/// An action's `until` (of the action at `key`): activation threshold 0.5 unless given.
fn compile_condition(
    src: Source,
    tasks: &[Task],
    until: Option<&Spanned<RawCondition>>,
    key: &str,
) -> Result<Condition, ConfigError> {
    let Some(c) = until else {
        return Ok(Condition {
            engaged_above: 0.5,
            ..Condition::default()
        });
    };
    let c = c.get_ref();
    let mut reached = Vec::new();
    for t in &c.reached {
        reached.push(task_index(src, tasks, t, &format!("{key}.until.reached"))?);
    }
    let mut engaged = Vec::new();
    for t in &c.engaged {
        engaged.push(task_index(src, tasks, t, &format!("{key}.until.engaged"))?);
    }
    Ok(Condition {
        reached,
        engaged,
        engaged_above: finite_or(
            src,
            &c.engaged_above,
            &format!("{key}.until.engaged_above"),
            0.5,
        )?,
        after_s: non_negative_or(src, &c.after_s, &format!("{key}.until.after_s"), 0.0)?,
    })
}

/// `[coordination]`: the scheme, the coordinator's weights and scales.
///
/// The course scheme has neither a constraint scale nor a stress feedback: setting one is
/// an error rather than silently ignored.
fn compile_coordination(c: &RawCoordination, src: Source) -> Result<Coordination, ConfigError> {
    let scheme = c.scheme.as_ref().map_or(Scheme::Tandem, |s| *s.get_ref());
    if scheme == Scheme::Course {
        let extra = [
            ("stress_gain", &c.stress_gain, "no grasp-stress feedback"),
            (
                "constraint_scale",
                &c.constraint_scale,
                "no constraint scale",
            ),
        ];
        for (key, value, what) in extra {
            if let Some(v) = value.as_ref().filter(|v| *v.get_ref() != default_of(key)) {
                return Err(src.error(
                    v.span(),
                    format!("coordination.{key}"),
                    format!(
                        "the course scheme has {what}: remove `{key}` or use scheme \"tandem\""
                    ),
                ));
            }
        }
    }
    Ok(Coordination {
        scheme,
        mu0: non_negative_or(src, &c.mu0, "coordination.mu0", 1e-3)?,
        stress_gain: non_negative_or(src, &c.stress_gain, "coordination.stress_gain", 0.0)?,
        constraint_scale: match &c.constraint_scale {
            Some(v) => finite_positive(src, v, "coordination.constraint_scale")?,
            None => 1.0,
        },
    })
}

/// The course scheme steps the arms' joints to look ahead (`crate::lookahead`): Pandas only.
fn check_course_robots(
    c: &RawCoordination,
    robots: &[Robot],
    src: Source,
) -> Result<(), ConfigError> {
    let Some(scheme) = c.scheme.as_ref().filter(|s| *s.get_ref() == Scheme::Course) else {
        return Ok(());
    };
    match robots.iter().find(|r| !matches!(r.model, RobotModel::Panda(_))) {
        Some(r) => Err(src.error(
            scheme.span(),
            "coordination.scheme",
            format!(
                "the course scheme is the course code's two-Panda mission; robot `{}` is not a panda",
                r.name
            ),
        )),
        None => Ok(()),
    }
}

/// The neutral value of a `[coordination]` key the course scheme lacks (what it runs with).
fn default_of(key: &str) -> f64 {
    if key == "stress_gain" {
        0.0
    } else {
        1.0
    }
}

/// Every controller's task list fits a status message (`MAX_TASKS`).
fn check_controllers(mission: &Mission, src: Source) -> Result<(), ConfigError> {
    for c in mission.controllers() {
        if c.tasks.len() > tandem_messages::MAX_TASKS {
            return Err(src.error(
                0..0,
                "tasks",
                format!(
                    "controller `{}` has {} tasks; at most {}",
                    c.name,
                    c.tasks.len(),
                    tandem_messages::MAX_TASKS
                ),
            ));
        }
    }
    Ok(())
}

/// The mission from its checked config, section by section in file order (so the first
/// error reported is the first one met).
fn compile(raw: RawConfig, src: Source) -> Result<Mission, ConfigError> {
    let m = &raw.mission;
    let (dt, max_time_s, transition_s, rate_hz) = compile_timing(m, src)?;
    let solver = compile_solver(&m.solver, src)?;
    let world = compile_world(&raw.world, src)?;
    let robots = compile_robots(&raw.robots, src)?;
    let goals = compile_goals(&raw.goals, src)?;
    let tasks = compile_tasks(&raw, src, &robots, &goals, &world)?;
    let actions = compile_actions(&raw, src, &tasks, &world)?;
    let coordination = compile_coordination(&raw.coordination, src)?;
    check_course_robots(&raw.coordination, &robots, src)?;
    let mission = Mission {
        name: m.name.clone(),
        file: src.name.to_string(),
        control: m.control,
        dt,
        max_time_s,
        transition_s,
        rate_hz,
        solver,
        world,
        robots,
        tasks,
        actions,
        coordination,
        faults: compile_faults(&raw.faults, src)?,
    };
    check_controllers(&mission, src)?;
    Ok(mission)
}

/// A task config being compiled: its fields, the names they resolve against, and the key
/// and span its errors point at.
struct TaskConfig<'a> {
    src: Source<'a>,
    t: &'a RawTask,
    kind: TaskKind,
    /// `tasks.<name>`.
    key: String,
    span: Range<usize>,
    goals: &'a BTreeMap<String, Isometry3<f64>>,
    world: &'a World,
}

impl TaskConfig<'_> {
    /// An optional finite number, `default` where unset.
    fn finite(
        &self,
        v: &Option<Spanned<f64>>,
        field: &str,
        default: f64,
    ) -> Result<f64, ConfigError> {
        finite_or(self.src, v, &format!("{}.{field}", self.key), default)
    }

    /// Widths and tolerances: a bell over an empty or negative band has no meaning.
    fn positive(
        &self,
        v: &Option<Spanned<f64>>,
        field: &str,
        default: f64,
    ) -> Result<f64, ConfigError> {
        match v {
            Some(x) => finite_positive(self.src, x, &format!("{}.{field}", self.key)),
            None => Ok(default),
        }
    }

    /// A finite number the task kind cannot do without.
    fn need(&self, v: &Option<Spanned<f64>>, field: &str) -> Result<f64, ConfigError> {
        match v {
            Some(_) => self.finite(v, field, 0.0),
            None => Err(self.src.error(
                self.span.clone(),
                &self.key,
                format!("a `{}` task needs `{field}`", self.kind.name()),
            )),
        }
    }

    /// The named goal pose of `goal`.
    fn goal(&self) -> Result<Isometry3<f64>, ConfigError> {
        let Some(g) = &self.t.goal else {
            return Err(self.src.error(
                self.span.clone(),
                &self.key,
                format!("a `{}` task needs `goal`", self.kind.name()),
            ));
        };
        self.goals.get(g.get_ref()).copied().ok_or_else(|| {
            self.src.error(
                g.span(),
                format!("{}.goal", self.key),
                format!(
                    "no goal named `{}` (goals are: {})",
                    g.get_ref(),
                    self.goals.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            )
        })
    }

    /// An optional `[low, high]` band with `low < high`.
    fn range(
        &self,
        v: &Option<Spanned<[f64; 2]>>,
        field: &str,
    ) -> Result<Option<[f64; 2]>, ConfigError> {
        let Some(r) = v else {
            return Ok(None);
        };
        let key = format!("{}.{field}", self.key);
        let x = finite(self.src, r, &key)?;
        if x[0] >= x[1] {
            return Err(self
                .src
                .error(r.span(), key, "expected [low, high] with low < high"));
        }
        Ok(Some(x))
    }

    /// The world's nodule, which the task needs.
    fn nodule(&self) -> Result<Vector3<f64>, ConfigError> {
        self.world.nodule.ok_or_else(|| {
            self.src.error(
                self.span.clone(),
                &self.key,
                "this task needs `world.nodule`",
            )
        })
    }

    /// The `[world.object]` a task of this kind (`what`) needs.
    fn object(&self, what: &str) -> Result<(), ConfigError> {
        match self.world.object {
            Some(_) => Ok(()),
            None => Err(self.src.error(
                self.span.clone(),
                &self.key,
                format!("{what} task needs `[world.object]`"),
            )),
        }
    }

    /// A heading's target: `toward` a point (the nodule or a goal's position) or a `yaw`.
    fn heading_target(&self) -> Result<HeadingTarget, ConfigError> {
        let t = self.t;
        Ok(match (&t.toward, &t.yaw) {
            (Some(_), Some(y)) => {
                return Err(self.src.error(
                    y.span(),
                    format!("{}.yaw", self.key),
                    "give either `toward` or `yaw`, not both",
                ))
            }
            (Some(to), None) if to.get_ref() == "nodule" => HeadingTarget::Point(self.nodule()?),
            (Some(to), None) => match self.goals.get(to.get_ref()) {
                Some(g) => HeadingTarget::Point(g.translation.vector),
                None => {
                    return Err(self.src.error(
                        to.span(),
                        format!("{}.toward", self.key),
                        format!(
                            "expected \"nodule\" or a goal name, found `{}`",
                            to.get_ref()
                        ),
                    ))
                }
            },
            (None, Some(_)) => HeadingTarget::Yaw(self.finite(&t.yaw, "yaw", 0.0)?),
            (None, None) => {
                return Err(self.src.error(
                    self.span.clone(),
                    &self.key,
                    "a heading task needs `toward` or `yaw`",
                ))
            }
        })
    }

    /// Every set field applies to the task's kind.
    fn check_fields(&self) -> Result<(), ConfigError> {
        let allowed = self.kind.fields();
        for (field, fspan) in self.t.set_fields() {
            if !allowed.contains(&field) {
                return Err(self.src.error(
                    fspan,
                    format!("{}.{field}", self.key),
                    format!(
                        "`{field}` does not apply to a `{}` task (it takes: {})",
                        self.kind.name(),
                        allowed.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The robots the task is about: the two of a rigid grasp (central control only), or
    /// its one `robot` (which may be left out when the mission has one). The first has the
    /// vehicle the kind may need.
    fn robots(&self, robots: &[Robot], control: Control) -> Result<Vec<usize>, ConfigError> {
        let (src, t, key, span) = (self.src, self.t, &self.key, &self.span);
        let robot_by_name = |n: &Spanned<String>, k: &str| -> Result<usize, ConfigError> {
            robots
                .iter()
                .position(|r| &r.name == n.get_ref())
                .ok_or_else(|| {
                    src.error(
                        n.span(),
                        k,
                        format!(
                            "no robot named `{}` (robots are: {})",
                            n.get_ref(),
                            robots
                                .iter()
                                .map(|r| r.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    )
                })
        };
        let mut task_robots = Vec::new();
        if self.kind == TaskKind::RigidGrasp {
            let Some(list) = &t.robots else {
                return Err(src.error(
                    span.clone(),
                    key,
                    "a rigid_grasp task needs `robots = [\"a\", \"b\"]`",
                ));
            };
            if list.get_ref().len() != 2 {
                return Err(src.error(
                    list.span(),
                    format!("{key}.robots"),
                    "expected exactly two robots",
                ));
            }
            for n in list.get_ref() {
                let s = Spanned::new(list.span(), n.clone());
                task_robots.push(robot_by_name(&s, &format!("{key}.robots"))?);
            }
            if control != Control::Central {
                return Err(src.error(
                    span.clone(),
                    key,
                    "a rigid_grasp task spans two robots: it needs `mission.control = \"central\"`",
                ));
            }
        } else {
            let robot = match &t.robot {
                Some(r) => robot_by_name(r, &format!("{key}.robot"))?,
                None if robots.len() == 1 => 0,
                None => {
                    return Err(src.error(
                        span.clone(),
                        key,
                        "missing `robot` (the mission has several)",
                    ))
                }
            };
            task_robots.push(robot);
        }
        let has_vehicle = matches!(robots[task_robots[0]].model, RobotModel::Uvms(_));
        if self.kind.needs_vehicle() && !has_vehicle {
            return Err(src.error(
                span.clone(),
                key,
                format!(
                    "a `{}` task needs a robot with a vehicle (model = \"uvms\")",
                    self.kind.name()
                ),
            ));
        }
        Ok(task_robots)
    }
}

/// The parameters every kind that moves toward something shares.
#[derive(Clone, Copy)]
struct Common {
    gain: f64,
    saturation: f64,
    norm: SaturationNorm,
    tolerance: Tolerance,
}

impl TaskConfig<'_> {
    /// `gain` (>= 0, 1 unless set), `saturation` (> 0, none unless set), tolerances.
    fn common(&self) -> Result<Common, ConfigError> {
        let t = self.t;
        let gain = non_negative_or(self.src, &t.gain, &format!("{}.gain", self.key), 1.0)?;
        let saturation = match &t.saturation {
            Some(s) => finite_positive(self.src, s, &format!("{}.saturation", self.key))?,
            None => f64::INFINITY,
        };
        let tolerance = Tolerance {
            position: self.positive(&t.position_tolerance, "position_tolerance", 0.01)?,
            angle: self.positive(&t.angle_tolerance, "angle_tolerance", 0.1)?,
        };
        Ok(Common {
            gain,
            saturation,
            norm: t
                .saturation_norm
                .as_ref()
                .map_or_else(Default::default, |n| *n.get_ref()),
            tolerance,
        })
    }

    /// The kinds about a pose goal: the tool's, the vehicle's, the carried object's.
    fn pose_kind(&self, c: Common) -> Result<Kind, ConfigError> {
        use TaskKind::*;
        let Common {
            gain,
            saturation,
            norm,
            tolerance,
        } = c;
        Ok(match self.kind {
            ToolPose | ToolPosition | ToolOrientation => Kind::ToolPose {
                goal: self.goal()?,
                part: match self.kind {
                    ToolPose => PosePart::Both,
                    ToolPosition => PosePart::Position,
                    _ => PosePart::Orientation,
                },
                gain,
                saturation,
                norm,
                tolerance,
            },
            VehiclePosition | VehicleOrientation => Kind::VehiclePose {
                goal: self.goal()?,
                part: if self.kind == VehiclePosition {
                    PosePart::Position
                } else {
                    PosePart::Orientation
                },
                gain,
                saturation,
                tolerance,
            },
            ObjectMotion => {
                self.object("an object_motion")?;
                Kind::ObjectMotion {
                    goal: self.goal()?,
                    gain,
                    saturation,
                    norm,
                    tolerance,
                }
            }
            _ => unreachable!("not a pose kind: {:?}", self.kind),
        })
    }

    /// The kinds about the vehicle and the seabed: altitudes, attitude, heading, nodule.
    fn vehicle_kind(&self, c: Common) -> Result<Kind, ConfigError> {
        use TaskKind::*;
        let t = self.t;
        let Common {
            gain, saturation, ..
        } = c;
        Ok(match self.kind {
            MinAltitude | VehicleMinAltitude => {
                let min = self.need(&t.min, "min")?;
                let band = self.positive(&t.band, "band", 0.05)?;
                Kind::MinAltitude {
                    vehicle: self.kind == VehicleMinAltitude,
                    min,
                    band,
                    target: self.finite(&t.target, "target", min + band)?,
                    gain,
                    saturation,
                }
            }
            HorizontalAttitude => Kind::HorizontalAttitude {
                activation: self
                    .range(&t.activation, "activation")?
                    .unwrap_or([0.1, 0.2]),
                gain,
                saturation,
            },
            Heading => Kind::Heading {
                target: self.heading_target()?,
                activation: self.range(&t.activation, "activation")?,
                gain,
                saturation,
                angle_tolerance: c.tolerance.angle,
            },
            DistanceToNodule => Kind::DistanceToNodule {
                point: self.nodule()?,
                target: self.need(&t.target, "target")?,
                band: self.positive(&t.band, "band", 0.1)?,
                gain,
                saturation,
            },
            Altitude => Kind::Altitude {
                target: self.need(&t.target, "target")?,
                gain,
                saturation,
                tolerance: c.tolerance.position,
            },
            _ => unreachable!("not a vehicle kind: {:?}", self.kind),
        })
    }

    /// The task's kind with its parameters; `robots` as [`TaskConfig::robots`] found them.
    fn kind_spec(&self, robots: &[usize]) -> Result<Kind, ConfigError> {
        use TaskKind::*;
        let t = self.t;
        let c = self.common()?;
        Ok(match self.kind {
            JointLimits => Kind::JointLimits {
                buffer: self.positive(&t.buffer, "buffer", 0.17)?,
                gain: c.gain,
                saturation: c.saturation,
            },
            ToolPose | ToolPosition | ToolOrientation | VehiclePosition | VehicleOrientation
            | ObjectMotion => self.pose_kind(c)?,
            MinAltitude | VehicleMinAltitude | HorizontalAttitude | Heading | DistanceToNodule
            | Altitude => self.vehicle_kind(c)?,
            VehicleNullVelocity => Kind::VehicleNullVelocity,
            Manipulability => Kind::Manipulability {
                min: self.need(&t.min, "min")?,
                band: self.positive(&t.band, "band", 0.02)?,
                gain: c.gain,
            },
            RigidGrasp => {
                self.object("a rigid_grasp")?;
                Kind::RigidGrasp {
                    other: robots[1],
                    stress_gain: non_negative_or(
                        self.src,
                        &t.stress_gain,
                        &format!("{}.stress_gain", self.key),
                        0.0,
                    )?,
                    scale: match &t.scale {
                        Some(v) => finite_positive(self.src, v, &format!("{}.scale", self.key))?,
                        None => 1.0,
                    },
                    tolerance: c.tolerance,
                }
            }
            Stop => Kind::Stop,
        })
    }
}

/// One task of the unified list: its fields apply to its kind, its robots exist (and have
/// what the kind needs), its goal and numbers check.
fn compile_task(
    src: Source,
    t: &Spanned<RawTask>,
    robots: &[Robot],
    goals: &BTreeMap<String, Isometry3<f64>>,
    world: &World,
    control: Control,
) -> Result<Task, ConfigError> {
    let span: Range<usize> = t.span();
    let t = t.get_ref();
    let config = TaskConfig {
        src,
        t,
        kind: *t.kind.get_ref(),
        key: format!("tasks.{}", t.name.get_ref()),
        span,
        goals,
        world,
    };
    config.check_fields()?;
    let task_robots = config.robots(robots, control)?;
    Ok(Task {
        name: t.name.get_ref().clone(),
        kind_name: config.kind,
        robot: task_robots[0],
        kind: config.kind_spec(&task_robots)?,
    })
}
