//! Parameter studies: one mission run in-process per value of a config key (the `--set`
//! mechanism), compared in one figure (the report's alignment-gain study).

use std::path::Path;

use anyhow::{anyhow, bail, Result};
use tandem_missions::{Kind, Mission};
use tandem_plot::{Figure, StudyRun};

use crate::sim::Simulation;

/// What the study compares: the error of one task of the unified list.
pub struct Study<'a> {
    pub config: &'a Path,
    /// Overrides applied to every run.
    pub overrides: &'a [String],
    /// The key studied (`tasks.alignment.gain`).
    pub param: &'a str,
    pub values: &'a [String],
    /// The task whose error is compared; by default the task the key belongs to.
    pub metric: Option<&'a str>,
}

/// The task named by `--metric`, or by a `tasks.<name>.<field>` key.
fn metric_task<'a>(study: &'a Study) -> Result<&'a str> {
    if let Some(m) = study.metric {
        return Ok(m);
    }
    match study.param.split('.').collect::<Vec<_>>().as_slice() {
        ["tasks", name, _] => Ok(name),
        _ => bail!(
            "--param {}: not a task key (tasks.<name>.<field>); name the task to compare with --metric",
            study.param
        ),
    }
}

/// The unit-labelled name of a task's main error (what `Outcome::error` measures).
fn error_label(kind: &Kind) -> &'static str {
    match kind {
        Kind::Heading { .. } | Kind::HorizontalAttitude { .. } => "misalignment (rad)",
        Kind::ToolPose { .. }
        | Kind::ObjectMotion { .. }
        | Kind::VehiclePose { .. }
        | Kind::DistanceToNodule { .. }
        | Kind::RigidGrasp { .. } => "distance (m)",
        Kind::MinAltitude { .. } | Kind::Altitude { .. } => "altitude error (m)",
        Kind::JointLimits { .. } => "joint-limit margin (rad)",
        Kind::Manipulability { .. } => "manipulability (1)",
        Kind::VehicleNullVelocity | Kind::Stop => "error (1)",
    }
}

/// Runs the mission once per value and draws the chosen task's error over time.
pub fn run(study: &Study) -> Result<Figure> {
    if study.values.is_empty() {
        bail!("--values: give at least one value");
    }
    let task_name = metric_task(study)?;
    let mut runs = Vec::with_capacity(study.values.len());
    let mut quantity = "";
    let mut mission_name = String::new();
    for value in study.values {
        let mut overrides = study.overrides.to_vec();
        overrides.push(format!("{}={value}", study.param));
        let mission = Mission::load(study.config, &overrides).map_err(|e| anyhow!("{e}"))?;
        let task = mission.task_index(task_name).ok_or_else(|| {
            anyhow!(
                "{}: no task named `{task_name}` to compare (tasks: {})",
                study.config.display(),
                mission
                    .tasks
                    .iter()
                    .map(|t| t.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
        quantity = error_label(&mission.tasks[task].kind);
        mission_name = mission.name.clone();
        let mut sim = Simulation::new(mission)?;
        let mut points = Vec::new();
        let summary =
            sim.run(|tick| points.push((tick.state.time_s, tick.outcomes[task].error)))?;
        runs.push(StudyRun {
            label: format!("{} = {value}", study.param),
            points,
            actions: summary
                .actions
                .iter()
                .map(|a| (a.name.clone(), a.start_s))
                .collect(),
            completed: summary.completed,
        });
    }
    Ok(tandem_plot::study_figure(
        &format!(
            "{mission_name}: `{task_name}` error for each {}",
            study.param
        ),
        quantity,
        &runs,
    ))
}
