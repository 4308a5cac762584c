//! The figures of a run, as data: what is recorded (states, phases, statuses, cooperation
//! messages) and what the project's own libraries derive from it (tool poses and task
//! errors from `tandem-missions`' views and tasks, pose errors from `tandem-robots`).
//!
//! One file per kind of figure: `uvms` (a UVMS's vehicle and tool), `arm` (a Panda
//! arm's velocity, goals and joints), `cooperation` (the object: grasp stress, the
//! cooperative velocities), `force` (a physics plant's internal force on the object), `timing` (a real-time run's timing); `probe` evaluates the
//! tasks. This file: the figures of a recording, and what they share.

mod arm;
mod cooperation;
mod force;
mod probe;
mod timing;
mod uvms;

use nalgebra::Vector3;
use tandem_messages::{ControllerStatus, MissionPhase, PlantState};
use tandem_missions::{Kind, Mission, RobotModel, Task};
use tandem_recording::{Recording, Stamped};

use crate::figure::{Content, Figure, Panel, Series, Span};

pub use timing::{histogram, TIMING_BUCKETS_US};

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

/// Every figure of a recording.
pub fn figures(mission: &Mission, rec: &Recording) -> Vec<Figure> {
    let end = rec.states.last().map_or(0.0, |s| s.t);
    let spans = action_spans(mission, &rec.phases, end);
    let mut figs = Vec::new();
    for (r, robot) in mission.robots.iter().enumerate() {
        match robot.model {
            RobotModel::Uvms(_) => figs.extend(uvms::figures(mission, rec, r)),
            RobotModel::Panda(_) => figs.extend(arm::figures(mission, rec, r)),
        }
    }
    if mission.world.object.is_some() {
        figs.push(cooperation::grasp_figure(mission, rec));
    }
    figs.extend(force::force_figure(mission, rec));
    if let Some(f) = cooperation::cooperation_figure(mission, rec) {
        figs.push(f);
    }
    for f in &mut figs {
        f.spans = spans.clone();
    }
    if let Some(f) = timing::timing_figure(mission, rec) {
        figs.push(f);
    }
    figs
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

/// The first task of `robot` whose kind `pick` accepts.
fn task_of(mission: &Mission, robot: usize, pick: impl Fn(&Kind) -> bool) -> Option<&Task> {
    mission
        .tasks
        .iter()
        .find(|t| t.robot == robot && pick(&t.kind))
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
