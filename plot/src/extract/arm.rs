//! A Panda arm's figures: desired vs actual velocity of its goal frame, distance to its
//! goals, joints against their limits.

use nalgebra::DVector;
use tandem_missions::{Kind, Mission, View};
use tandem_recording::Recording;

use super::probe::{probe, views};
use super::{action_at, figure, series, statuses_of, task_status, times, RobotRun};
use crate::figure::{Figure, Panel, Series};

/// Every figure of Panda arm `r`.
pub(super) fn figures(mission: &Mission, rec: &Recording, r: usize) -> Vec<Figure> {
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
