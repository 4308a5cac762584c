//! The grasp's forces (a physics plant: MuJoCo): the internal force and torque on the
//! held object, per tick, with the run's largest.

use tandem_missions::{Engine, Mission};
use tandem_recording::Recording;

use super::{figure, series, times};
use crate::figure::{Figure, Panel};

/// The internal force and torque on the object (None for the kinematic plant, which has
/// no forces).
pub(super) fn force_figure(mission: &Mission, rec: &Recording) -> Option<Figure> {
    if mission.plant.engine != Engine::Mujoco || mission.world.object.is_none() {
        return None;
    }
    let t = times(&rec.states);
    let f = |pick: fn(&tandem_messages::GraspForce) -> f64| {
        rec.states.iter().map(move |s| pick(&s.msg.grasp_force))
    };
    Some(figure(
        "grasp_force",
        &format!(
            "{}: internal force and torque on the object (the part of the grasp wrenches that cancels across the arms)",
            mission.name
        ),
        2,
        vec![
            Panel::lines(
                "force",
                "internal force (N)",
                vec![
                    series("this tick", 0, &t, f(|g| g.internal_n)),
                    series("largest so far", 1, &t, f(|g| g.max_internal_n)),
                ],
            ),
            Panel::lines(
                "torque",
                "internal torque (N m)",
                vec![
                    series("this tick", 0, &t, f(|g| g.internal_nm)),
                    series("largest so far", 1, &t, f(|g| g.max_internal_nm)),
                ],
            ),
        ],
    ))
}
