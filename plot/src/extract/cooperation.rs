//! The object's figures: the grasp stress, and the cooperation (each arm's request
//! against the coordinator's cooperative velocity, the weights).

use std::collections::BTreeMap;

use tandem_missions::Mission;
use tandem_recording::Recording;

use super::{figure, series, times};
use crate::figure::{Figure, Panel, Series};

/// The grasp stress: how far apart the object poses the arms imply are.
pub(super) fn grasp_figure(mission: &Mission, rec: &Recording) -> Figure {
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
pub(super) fn cooperation_figure(mission: &Mission, rec: &Recording) -> Option<Figure> {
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
