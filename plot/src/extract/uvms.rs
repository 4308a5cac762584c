//! A UVMS's figures: altitude and attitude; distance and misalignment to the vehicle
//! goal, to the nodule; the tool's to its goal at the nodule.

use nalgebra::Vector3;
use tandem_missions::tasks::HeadingTarget;
use tandem_missions::{Kind, Mission, View};
use tandem_recording::Recording;
use tandem_robots::frames::{cartesian_error, reduced_versor_lemma};

use super::probe::{outcome, views};
use super::{figure, series, times, vector_series, RobotRun};
use crate::figure::{Figure, Panel};

/// Every figure of UVMS `r`.
pub(super) fn figures(mission: &Mission, rec: &Recording, r: usize) -> Vec<Figure> {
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
