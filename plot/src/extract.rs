//! The figures of a run, as data: what is recorded (states, phases, statuses, cooperation
//! messages) and what the project's own libraries derive from it (tool poses and task
//! errors from `tandem-missions`' views and tasks, pose errors from `tandem-robots`).

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector3};
use tandem_messages::protocol::{Stage, STAGES};
use tandem_messages::{ControllerStatus, MissionPhase, PlantState};
use tandem_missions::tasks::HeadingTarget;
use tandem_missions::view::object_pose;
use tandem_missions::{Kind, Mission, RobotModel, Task, View};
use tandem_recording::{Recording, Stamped};
use tandem_robots::frames::{cartesian_error, reduced_versor_lemma};
use tandem_tpik::Solver;
use tandem_tpik::SolverParams;

use crate::figure::{Content, Figure, Panel, Series, Span};

/// The mission's actions over time, from `/mission/phase`: one span per run of ticks with
/// the same action, the last one ending with the last state.
pub fn action_spans(mission: &Mission, phases: &[Stamped<MissionPhase>], end: f64) -> Vec<Span> {
    let mut spans: Vec<Span> = Vec::new();
    for p in phases {
        let action = p.msg.action as usize;
        if spans.last().is_some_and(|s| s.action == action) {
            continue;
        }
        if let Some(last) = spans.last_mut() {
            last.end = p.t;
        }
        let name = mission
            .actions
            .get(action)
            .map_or_else(|| format!("action {action}"), |a| a.name.clone());
        spans.push(Span {
            name,
            action,
            start: p.t,
            end,
        });
    }
    spans
}

/// A solver that applies nothing and keeps the last level it was given: evaluating a task
/// of the library on it yields the task's own activation, Jacobian and reference.
struct Probe {
    activation: DVector<f64>,
    jacobian: DMatrix<f64>,
    reference: DVector<f64>,
}

impl<const N: usize> Solver<N> for Probe {
    fn with_params(_: SolverParams) -> Self {
        Probe {
            activation: DVector::zeros(0),
            jacobian: DMatrix::zeros(0, N),
            reference: DVector::zeros(0),
        }
    }

    fn reset(&mut self) {}

    fn level<const R: usize>(
        &mut self,
        activation: &SVector<f64, R>,
        jacobian: &SMatrix<f64, R, N>,
        reference: &SVector<f64, R>,
    ) -> bool {
        self.activation = DVector::from_column_slice(activation.as_slice());
        self.jacobian = DMatrix::from_column_slice(R, N, jacobian.as_slice());
        self.reference = DVector::from_column_slice(reference.as_slice());
        true
    }

    fn finish(&mut self) -> SVector<f64, N> {
        SVector::zeros()
    }
}

/// The level a task would apply at full activation (transition factor 1).
fn probe<const N: usize>(task: &Task, view: &View<N>) -> Probe {
    let mut p = <Probe as Solver<N>>::with_params(SolverParams::default());
    task.apply(view, 1.0, &mut p);
    p
}

/// A robot's view at every recorded state (grasping the object at the first state that
/// has it attached, as the controllers do when the grasp action starts).
fn views<const N: usize>(
    mission: &Mission,
    robot: usize,
    states: &[Stamped<PlantState>],
) -> Vec<View<N>> {
    let mut view = View::<N>::new(mission, &[robot]);
    let mut out = Vec::with_capacity(states.len());
    for s in states {
        view.update(&s.msg);
        if s.msg.object.attached == 1 && view.robots[0].tool_to_object.is_none() {
            view.grasp(&object_pose(&s.msg.object));
            view.update(&s.msg);
        } else if s.msg.object.attached == 0 {
            view.robots[0].tool_to_object = None;
            view.robots[0].object = None;
        }
        out.push(view.clone());
    }
    out
}

fn times(states: &[Stamped<PlantState>]) -> Vec<f64> {
    states.iter().map(|s| s.t).collect()
}

fn series(label: &str, color: usize, t: &[f64], y: impl IntoIterator<Item = f64>) -> Series {
    Series::new(label, color, t.iter().copied().zip(y).collect())
}

/// `x, y, z` and the norm of a vector series.
fn vector_series(t: &[f64], v: &[Vector3<f64>], norm: &str) -> Vec<Series> {
    let mut out: Vec<Series> = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(i, axis)| series(axis, i, t, v.iter().map(|v| v[i])))
        .collect();
    out.push(series(norm, 6, t, v.iter().map(|v| v.norm())).dashed());
    out
}

/// The phase each state followed (the state carries it).
fn action_at(state: &PlantState) -> usize {
    state.phase.action as usize
}

/// Every figure of a recording.
pub fn figures(mission: &Mission, rec: &Recording) -> Vec<Figure> {
    let end = rec.states.last().map_or(0.0, |s| s.t);
    let spans = action_spans(mission, &rec.phases, end);
    let mut figs = Vec::new();
    for (r, robot) in mission.robots.iter().enumerate() {
        match robot.model {
            RobotModel::Uvms(_) => figs.extend(uvms_figures(mission, rec, r)),
            RobotModel::Panda(_) => figs.extend(arm_figures(mission, rec, r)),
        }
    }
    if mission.world.object.is_some() {
        figs.push(grasp_figure(mission, rec));
    }
    if let Some(f) = cooperation_figure(mission, rec) {
        figs.push(f);
    }
    for f in &mut figs {
        f.spans = spans.clone();
    }
    if let Some(f) = timing_figure(mission, rec) {
        figs.push(f);
    }
    figs
}

/// The first task of `robot` whose kind `pick` accepts.
fn task_of(mission: &Mission, robot: usize, pick: impl Fn(&Kind) -> bool) -> Option<&Task> {
    mission
        .tasks
        .iter()
        .find(|t| t.robot == robot && pick(&t.kind))
}

/// The UVMS: altitude and attitude; distance and misalignment to the vehicle goal, to the
/// nodule; the tool's to its goal at the nodule.
fn uvms_figures(mission: &Mission, rec: &Recording, r: usize) -> Vec<Figure> {
    let run = RobotRun {
        mission,
        rec,
        r,
        t: times(&rec.states),
    };
    let views = views::<13>(mission, r, &rec.states);
    let mut figs = vec![altitude_attitude_figure(&run, &views)];
    figs.extend(vehicle_goal_figure(&run, &views));
    figs.extend(vehicle_nodule_figure(&run, &views));
    figs.extend(tool_nodule_figure(&run, &views));
    figs
}

/// One robot of a recorded run, with the times of its states (s).
struct RobotRun<'a> {
    mission: &'a Mission,
    rec: &'a Recording,
    /// The robot's index in the mission.
    r: usize,
    t: Vec<f64>,
}

impl RobotRun<'_> {
    fn name(&self) -> &str {
        &self.mission.robots[self.r].name
    }

    /// The first task of this robot whose kind `pick` accepts.
    fn task(&self, pick: impl Fn(&Kind) -> bool) -> Option<&Task> {
        task_of(self.mission, self.r, pick)
    }
}

/// The vehicle of a UVMS view.
fn vehicle(v: &View<13>) -> tandem_missions::view::VehicleView {
    v.robots[0].vehicle.expect("a UVMS view has its vehicle")
}

/// Distance and misalignment panels (the two halves of a [`cartesian_error`] series).
fn error_panels(
    t: &[f64],
    errors: &[(Vector3<f64>, Vector3<f64>)],
    distance: &str,
    misalignment: &str,
) -> Vec<Panel> {
    let lin: Vec<_> = errors.iter().map(|e| e.1).collect();
    let ang: Vec<_> = errors.iter().map(|e| e.0).collect();
    vec![
        Panel::lines(
            distance,
            "distance (m)",
            vector_series(t, &lin, "|distance|"),
        ),
        Panel::lines(
            misalignment,
            "misalignment (rad)",
            vector_series(t, &ang, "|misalignment|"),
        ),
    ]
}

/// Altitude (the plant's sensor) against the altitude tasks' levels, and horizontal
/// attitude.
fn altitude_attitude_figure(run: &RobotRun, views: &[View<13>]) -> Figure {
    let (states, t, r) = (&run.rec.states, &run.t, run.r);
    let mut altitude = Panel::lines(
        "vehicle altitude above the seabed",
        "altitude (m)",
        vec![series(
            "altitude",
            0,
            t,
            states.iter().map(|s| s.msg.robots[r].altitude),
        )],
    );
    for task in run.mission.tasks.iter().filter(|t| t.robot == r) {
        match task.kind {
            Kind::MinAltitude {
                vehicle: true, min, ..
            } => altitude.levels.push((format!("{} min", task.name), min)),
            Kind::Altitude { target, .. } => altitude
                .levels
                .push((format!("{} target", task.name), target)),
            _ => {}
        }
    }
    let attitude = Panel::lines(
        "vehicle attitude",
        "angle (rad)",
        vec![
            series(
                "roll",
                0,
                t,
                states.iter().map(|s| s.msg.robots[r].vehicle[3]),
            ),
            series(
                "pitch",
                1,
                t,
                states.iter().map(|s| s.msg.robots[r].vehicle[4]),
            ),
            series(
                "tilt from horizontal",
                6,
                t,
                views.iter().map(|v| {
                    let kv: Vector3<f64> = vehicle(v).rotation.column(2).into_owned();
                    reduced_versor_lemma(&Vector3::z(), &kv).norm()
                }),
            )
            .dashed(),
        ],
    );
    figure(
        "altitude_attitude",
        &format!("{}: altitude and horizontal attitude", run.name()),
        1,
        vec![altitude, attitude],
    )
}

/// The vehicle goal (of the vehicle pose task), if the robot has one.
fn vehicle_goal_figure(run: &RobotRun, views: &[View<13>]) -> Option<Figure> {
    let Some(Kind::VehiclePose { goal, .. }) = run
        .task(|k| matches!(k, Kind::VehiclePose { .. }))
        .map(|t| &t.kind)
    else {
        return None;
    };
    let errors: Vec<_> = views
        .iter()
        .map(|v| cartesian_error(&vehicle(v).pose.isometry(), goal))
        .collect();
    Some(figure(
        "vehicle_goal",
        &format!(
            "{}: vehicle distance and misalignment to its goal",
            run.name()
        ),
        2,
        error_panels(
            &run.t,
            &errors,
            "distance to the vehicle goal",
            "misalignment to the vehicle goal",
        ),
    ))
}

/// The nodule: distance from the vehicle (and the distance task's), misalignment of its x
/// axis (horizontal).
fn vehicle_nodule_figure(run: &RobotRun, views: &[View<13>]) -> Option<Figure> {
    let nodule = run.mission.world.nodule?;
    let t = &run.t;
    let dist: Vec<_> = views
        .iter()
        .map(|v| nodule - vehicle(v).pose.position)
        .collect();
    let mis: Vec<_> = views
        .iter()
        .map(|v| heading_jacobian_rho(&vehicle(v), nodule))
        .collect();
    let mut distance = Panel::lines(
        "distance from the vehicle to the nodule",
        "distance (m)",
        vector_series(t, &dist, "|distance|"),
    );
    if let Some(task) = run.task(|k| matches!(k, Kind::DistanceToNodule { .. })) {
        let d: Vec<f64> = views.iter().map(|v| outcome(task, v).error).collect();
        distance
            .content
            .push(series("horizontal, from the arm base", 3, t, d).dashed());
        if let Kind::DistanceToNodule { target, .. } = task.kind {
            distance
                .levels
                .push((format!("{} target", task.name), target));
        }
    }
    Some(figure(
        "vehicle_nodule",
        &format!(
            "{}: vehicle distance and misalignment to the nodule",
            run.name()
        ),
        2,
        vec![
            distance,
            Panel::lines(
                "misalignment of the vehicle x axis to the nodule (horizontal)",
                "misalignment (rad)",
                vector_series(t, &mis, "|misalignment|"),
            ),
        ],
    ))
}

/// The tool toward its goal at the nodule, if the robot has a tool pose task.
fn tool_nodule_figure(run: &RobotRun, views: &[View<13>]) -> Option<Figure> {
    let Some(Kind::ToolPose { goal, .. }) = run
        .task(|k| matches!(k, Kind::ToolPose { .. }))
        .map(|t| &t.kind)
    else {
        return None;
    };
    let errors: Vec<_> = views
        .iter()
        .map(|v| cartesian_error(&v.robots[0].tool, goal))
        .collect();
    Some(figure(
        "tool_nodule",
        &format!(
            "{}: tool distance and misalignment to the nodule",
            run.name()
        ),
        2,
        error_panels(
            &run.t,
            &errors,
            "tool distance to the nodule",
            "tool misalignment to its goal orientation",
        ),
    ))
}

fn heading_jacobian_rho(
    v: &tandem_missions::view::VehicleView,
    nodule: Vector3<f64>,
) -> Vector3<f64> {
    tandem_missions::tasks::heading_jacobian::<13>(v, 0, &HeadingTarget::Point(nodule)).0
}

fn outcome<const N: usize>(task: &Task, view: &View<N>) -> tandem_missions::Outcome {
    let mut p = <Probe as Solver<N>>::with_params(SolverParams::default());
    task.apply(view, 0.0, &mut p)
}

impl Content {
    fn push(&mut self, s: Series) {
        if let Content::Lines(v) = self {
            v.push(s);
        }
    }
}

fn figure(name: &str, title: &str, columns: usize, panels: Vec<Panel>) -> Figure {
    Figure {
        name: name.into(),
        title: title.into(),
        columns,
        panels,
        spans: Vec::new(),
    }
}

/// A Panda arm: desired vs actual velocity of its goal frame, distance to its goals, joints
/// against their limits.
fn arm_figures(mission: &Mission, rec: &Recording, r: usize) -> Vec<Figure> {
    let run = RobotRun {
        mission,
        rec,
        r,
        t: times(&rec.states),
    };
    let views = views::<7>(mission, r, &rec.states);
    let mut figs = vec![velocity_figure(&run, &views)];
    figs.extend(goals_figure(&run));
    figs.push(joints_figure(&run, &views));
    figs
}

/// The arm's motion task of the current action (tool pose while reaching, object motion
/// while carrying): its reference ("desired") and the twist the applied joint velocities
/// produce through the same task Jacobian ("actual").
fn velocity_figure(run: &RobotRun, views: &[View<7>]) -> Figure {
    let (mission, states, r, t) = (run.mission, &run.rec.states, run.r, &run.t);
    let motion = |action: usize| {
        mission.tasks.iter().enumerate().find(|(i, task)| {
            task.robot == r
                && mission.actions[action].tasks.contains(*i)
                && matches!(task.kind, Kind::ToolPose { .. } | Kind::ObjectMotion { .. })
        })
    };
    let mut desired = vec![[f64::NAN; 6]; states.len()];
    let mut actual = vec![[f64::NAN; 6]; states.len()];
    for k in 0..states.len().saturating_sub(1) {
        let Some((_, task)) = motion(action_at(&states[k].msg)) else {
            continue;
        };
        let p = probe(task, &views[k]);
        if p.reference.len() != 6 {
            continue;
        }
        let qdot = DVector::from_column_slice(&states[k + 1].msg.robots[r].qdot);
        let achieved = &p.jacobian * qdot;
        for i in 0..6 {
            desired[k][i] = p.reference[i];
            actual[k][i] = achieved[i];
        }
    }
    let twist_panel = |title: &str, unit: &str, rows: [usize; 3]| {
        let mut s = Vec::new();
        for (c, (axis, row)) in ["x", "y", "z"].iter().zip(rows).enumerate() {
            s.push(series(
                &format!("{axis} actual"),
                c,
                t,
                actual.iter().map(|v| v[row]),
            ));
            s.push(
                series(
                    &format!("{axis} desired"),
                    c,
                    t,
                    desired.iter().map(|v| v[row]),
                )
                .dashed(),
            );
        }
        Panel::lines(title, unit, s)
    };
    let name = run.name();
    figure(
        &format!("velocity_{name}"),
        &format!(
            "{name}: desired (task reference) and actual velocity of the tool / carried object"
        ),
        1,
        vec![
            twist_panel("angular velocity", "angular velocity (rad/s)", [0, 1, 2]),
            twist_panel("linear velocity", "linear velocity (m/s)", [3, 4, 5]),
        ],
    )
}

/// Distance and misalignment to each goal, as the controller reported them (while each
/// goal's action runs); none without the controller's statuses.
fn goals_figure(run: &RobotRun) -> Option<Figure> {
    let (mission, r) = (run.mission, run.r);
    let statuses = statuses_of(mission, run.rec, r)?;
    let mut dist = Vec::new();
    let mut ang = Vec::new();
    for (c, (i, task)) in mission
        .tasks
        .iter()
        .enumerate()
        .filter(|(_, task)| {
            task.robot == r
                && matches!(task.kind, Kind::ToolPose { .. } | Kind::ObjectMotion { .. })
        })
        .enumerate()
    {
        let pick = |f: fn(&tandem_messages::TaskStatus) -> f64| {
            statuses
                .iter()
                .map(|s| {
                    let current = mission.actions[s.msg.action as usize].tasks.contains(i);
                    match task_status(&s.msg, i) {
                        Some(ts) if current => (s.t, f(ts)),
                        _ => (s.t, f64::NAN),
                    }
                })
                .collect::<Vec<_>>()
        };
        dist.push(Series::new(&task.name, c, pick(|ts| ts.error)));
        ang.push(Series::new(&task.name, c, pick(|ts| ts.angle_error)));
    }
    let name = run.name();
    Some(figure(
        &format!("goals_{name}"),
        &format!("{name}: distance and misalignment to its goals (while each goal's action runs)"),
        1,
        vec![
            Panel::lines("distance to the goal", "distance (m)", dist),
            Panel::lines("misalignment to the goal", "misalignment (rad)", ang),
        ],
    ))
}

/// Joints against their limits, and the joint-limit task's activation (per joint as the
/// task computes it, and as the controller reported it with the transition).
fn joints_figure(run: &RobotRun, views: &[View<7>]) -> Figure {
    let (mission, states, r, t) = (run.mission, &run.rec.states, run.r, &run.t);
    let (qmin, qmax) = mission.robots[r].model.joint_limits();
    let mut panels: Vec<Panel> = (0..7)
        .map(|j| {
            let mut p = Panel::lines(
                format!("joint {}", j + 1),
                "position (rad)",
                vec![series(
                    &format!("q{}", j + 1),
                    0,
                    t,
                    states.iter().map(|s| s.msg.robots[r].q[j]),
                )],
            );
            p.levels = vec![("min".into(), qmin[j]), ("max".into(), qmax[j])];
            p
        })
        .collect();
    if let Some((i, task)) = mission
        .tasks
        .iter()
        .enumerate()
        .find(|(_, task)| task.robot == r && matches!(task.kind, Kind::JointLimits { .. }))
    {
        let per_joint: Vec<DVector<f64>> =
            views.iter().map(|v| probe(task, v).activation).collect();
        let mut s: Vec<Series> = (0..7)
            .map(|j| series(&format!("q{}", j + 1), j, t, per_joint.iter().map(|a| a[j])))
            .collect();
        if let Some(statuses) = statuses_of(mission, run.rec, r) {
            s.push(
                Series::new(
                    "task (with transition)",
                    6,
                    statuses
                        .iter()
                        .map(|st| {
                            (
                                st.t,
                                task_status(&st.msg, i).map_or(f64::NAN, |ts| ts.activation),
                            )
                        })
                        .collect(),
                )
                .dashed(),
            );
        }
        panels.push(Panel::lines("joint-limit activation", "activation (1)", s));
    }
    let name = run.name();
    figure(
        &format!("joints_{name}"),
        &format!("{name}: joint positions against their limits"),
        4,
        panels,
    )
}

/// Statuses of the controller that runs robot `r`'s tasks.
fn statuses_of<'a>(
    mission: &Mission,
    rec: &'a Recording,
    r: usize,
) -> Option<&'a Vec<Stamped<ControllerStatus>>> {
    let spec = mission
        .controllers()
        .into_iter()
        .find(|c| c.robots.contains(&r))?;
    rec.statuses.get(&spec.name)
}

/// The status of unified task `task` in a controller's status.
pub fn task_status(s: &ControllerStatus, task: usize) -> Option<&tandem_messages::TaskStatus> {
    s.tasks[..(s.task_count as usize).min(s.tasks.len())]
        .iter()
        .find(|ts| ts.task as usize == task)
}

/// The grasp stress: how far apart the object poses the arms imply are.
fn grasp_figure(mission: &Mission, rec: &Recording) -> Figure {
    let t = times(&rec.states);
    figure(
        "grasp_stress",
        &format!(
            "{}: grasp stress (disagreement of the object poses the arms imply)",
            mission.name
        ),
        2,
        vec![
            Panel::lines(
                "position",
                "stress (mm)",
                vec![series(
                    "position",
                    0,
                    &t,
                    rec.states
                        .iter()
                        .map(|s| s.msg.object.stress_position_m * 1e3),
                )],
            ),
            Panel::lines(
                "orientation",
                "stress (mrad)",
                vec![series(
                    "angle",
                    1,
                    &t,
                    rec.states
                        .iter()
                        .map(|s| s.msg.object.stress_angle_rad * 1e3),
                )],
            ),
        ],
    )
}

/// Cooperative missions: each arm's non-cooperative object twist (its request) against the
/// coordinator's cooperative one, and the weights `mu`.
fn cooperation_figure(mission: &Mission, rec: &Recording) -> Option<Figure> {
    if rec.coop.is_empty() {
        return None;
    }
    let coop: BTreeMap<u64, &tandem_messages::CoopVelocity> = rec
        .coop
        .iter()
        .map(|c| (c.msg.header.tick, &c.msg))
        .collect();
    let mut panels = Vec::new();
    for (r, robot) in mission.robots.iter().enumerate() {
        let Some(requests) = rec.requests.get(&robot.name) else {
            continue;
        };
        for (kind, unit, rows) in [
            ("angular", "angular velocity (rad/s)", [0, 1, 2]),
            ("linear", "linear velocity (m/s)", [3, 4, 5]),
        ] {
            let mut s = Vec::new();
            for (c, (axis, row)) in ["x", "y", "z"].iter().zip(rows).enumerate() {
                s.push(Series::new(
                    format!("{axis} cooperative"),
                    c,
                    requests
                        .iter()
                        .map(|q| {
                            let y = coop
                                .get(&q.msg.header.tick)
                                .map_or(f64::NAN, |v| v.xtilde[r][row]);
                            (q.t, y)
                        })
                        .collect(),
                ));
                s.push(
                    Series::new(
                        format!("{axis} non-cooperative"),
                        c,
                        requests.iter().map(|q| (q.t, q.msg.xdot_nc[row])).collect(),
                    )
                    .dashed(),
                );
            }
            panels.push(Panel::lines(
                format!("{}: object {kind} velocity", robot.name),
                unit,
                s,
            ));
        }
    }
    let weights = mission
        .robots
        .iter()
        .enumerate()
        .map(|(r, robot)| {
            Series::new(
                &robot.name,
                r,
                rec.coop.iter().map(|c| (c.t, c.msg.weights[r])).collect(),
            )
        })
        .collect();
    panels.push(Panel::lines(
        "cooperation weights mu",
        "mu (twist norm)",
        weights,
    ));
    Some(figure(
        "cooperation",
        &format!(
            "{}: non-cooperative (request) and cooperative (coordinator) object velocities",
            mission.name
        ),
        2,
        panels,
    ))
}

/// Histogram buckets of the timing figure (us), finer where a 1 ms tick spends its time;
/// the last bucket is open.
pub const TIMING_BUCKETS_US: [f64; 12] = [
    0.0, 25.0, 50.0, 100.0, 150.0, 200.0, 300.0, 400.0, 600.0, 800.0, 1000.0, 2000.0,
];

/// Ticks per bucket of [`TIMING_BUCKETS_US`], labelled by the bucket's lower edge.
pub fn histogram(values: impl Iterator<Item = f64>) -> Vec<(String, f64)> {
    let b = &TIMING_BUCKETS_US;
    let mut counts = vec![0.0; b.len()];
    for v in values {
        let i = b.iter().rposition(|edge| v >= *edge).unwrap_or(0);
        counts[i] += 1.0;
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(i, n)| {
            // The lower edge: short enough for a dozen bars side by side.
            let label = match b.get(i + 1) {
                Some(_) => format!("{}", b[i]),
                None => format!("{}+", b[i]),
            };
            (label, n)
        })
        .collect()
}

/// Short names of the stages, for a dozen bars side by side.
const STAGE_SHORT: [&str; STAGES] = ["pub", "1st", "req", "coord", "2nd", "cmd"];

/// Per robot: the stages of its commands' periods (docs/ARCHITECTURE.md, "One period"),
/// p50 and p99 side by side, from the plant's timing summary.
fn stage_panels(mission: &Mission, rec: &Recording) -> Vec<Panel> {
    let Some(t) = &rec.timing else {
        return Vec::new();
    };
    let mut panels = Vec::new();
    for (r, robot) in mission.robots.iter().enumerate() {
        let stages = t.stages_us[r];
        if stages.iter().all(|s| s[2] == 0.0) {
            continue;
        }
        let bars = Stage::ALL
            .iter()
            .zip(STAGE_SHORT)
            .flat_map(|(st, short)| {
                let [p50, p99, _] = stages[*st as usize];
                [(format!("{short} 50"), p50), (format!("{short} 99"), p99)]
            })
            .collect();
        panels.push(Panel {
            title: format!("{}: the period, stage by stage (p50, p99)", robot.name),
            x_label: "stage".into(),
            y_label: "us".into(),
            content: Content::Bars(bars),
            levels: Vec::new(),
        });
    }
    panels
}

/// Real-time runs: histograms of the per-tick lateness and state-to-command latency the
/// plant stamps into every state; for older recordings, bars of the summary statistics.
fn timing_figure(mission: &Mission, rec: &Recording) -> Option<Figure> {
    let per_tick = rec.states.iter().any(|s| s.msg.lateness_us > 0.0);
    let t = rec.timing.as_ref();
    if !per_tick && t.is_none() {
        return None;
    }
    let stats = |v: &[f64; 3]| {
        vec![
            ("p50".to_string(), v[0]),
            ("p99".to_string(), v[1]),
            ("max".to_string(), v[2]),
        ]
    };
    let summary = |v: &[f64; 3]| format!("p50 {:.0}, p99 {:.0}, max {:.0} us", v[0], v[1], v[2]);
    let (x_label, y_label) = if per_tick {
        ("from (us)", "ticks")
    } else {
        ("statistic", "us")
    };
    let panel = |title: String, content: Content| Panel {
        title,
        x_label: x_label.into(),
        y_label: y_label.into(),
        content,
        levels: Vec::new(),
    };
    let lateness_title = match t {
        Some(t) => format!(
            "tick lateness ({}; {} misses, longest run {})",
            summary(&t.lateness_us),
            t.deadline_misses,
            t.longest_miss_run
        ),
        None => "tick lateness behind the deadline".to_string(),
    };
    let lateness = if per_tick {
        histogram(
            rec.states
                .iter()
                .map(|s| s.msg.lateness_us)
                .filter(|v| *v > 0.0),
        )
    } else {
        stats(&t.expect("a summary without per-tick data").lateness_us)
    };
    let mut panels = vec![panel(lateness_title, Content::Bars(lateness))];
    for (r, robot) in mission.robots.iter().enumerate() {
        let title = match t {
            Some(t) => format!(
                "{}: state-to-command latency ({}; {} late)",
                robot.name,
                summary(&t.latency_us[r]),
                t.late_commands[r]
            ),
            None => format!("{}: state-to-command latency", robot.name),
        };
        let content = if per_tick {
            histogram(
                rec.states
                    .iter()
                    .map(|s| s.msg.command_latency_us[r])
                    .filter(|v| *v > 0.0),
            )
        } else {
            stats(&t.expect("a summary without per-tick data").latency_us[r])
        };
        panels.push(panel(title, Content::Bars(content)));
    }
    panels.extend(stage_panels(mission, rec));
    let ticks = t.map_or(rec.states.len() as u64, |t| t.ticks);
    Some(figure(
        "timing",
        &format!(
            "{}: real-time timing over {} ticks ({})",
            mission.name,
            ticks,
            if per_tick {
                "per tick, as the plant stamped each state"
            } else {
                "summary statistics recorded by the plant"
            }
        ),
        // Two per row: the titles carry the statistics.
        panels.len().min(2),
        panels,
    ))
}
