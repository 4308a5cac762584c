//! Pose tasks: the tool's or the carried object's pose toward a goal.

use nalgebra::{Isometry3, SMatrix, SVector, Vector3};
use tandem_robots::frames::cartesian_error;
use tandem_tpik::Solver;

use crate::model::{PosePart, SaturationNorm, Tolerance};
use crate::tasks::level::{level, saturate_in, Outcome, Twist};

/// `gain [sat(ang); sat(lin)]`.
pub(super) fn pose_reference(
    ang: &Vector3<f64>,
    lin: &Vector3<f64>,
    gain: f64,
    saturation: f64,
    norm: SaturationNorm,
) -> Twist {
    let a = saturate_in(&(ang * gain), saturation, norm);
    let l = saturate_in(&(lin * gain), saturation, norm);
    Twist::new(a.x, a.y, a.z, l.x, l.y, l.z)
}

#[allow(clippy::too_many_arguments)]
pub(super) fn pose_task<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    pose: &Isometry3<f64>,
    jacobian: &SMatrix<f64, 6, N>,
    goal: &Isometry3<f64>,
    part: PosePart,
    (gain, saturation, norm): (f64, f64, SaturationNorm),
    tolerance: &Tolerance,
) -> Outcome {
    let (ang, lin) = cartesian_error(pose, goal);
    let x = pose_reference(&ang, &lin, gain, saturation, norm);
    let activation = match part {
        PosePart::Both => level(stack, factor, Twist::repeat(1.0), jacobian, &x),
        PosePart::Orientation => level(
            stack,
            factor,
            SVector::<f64, 3>::repeat(1.0),
            &jacobian.fixed_rows::<3>(0).into_owned(),
            &x.fixed_rows::<3>(0).into_owned(),
        ),
        PosePart::Position => level(
            stack,
            factor,
            SVector::<f64, 3>::repeat(1.0),
            &jacobian.fixed_rows::<3>(3).into_owned(),
            &x.fixed_rows::<3>(3).into_owned(),
        ),
    };
    let (e, a) = (lin.norm(), ang.norm());
    let reached = match part {
        PosePart::Both => e < tolerance.position && a < tolerance.angle,
        PosePart::Position => e < tolerance.position,
        PosePart::Orientation => a < tolerance.angle,
    };
    Outcome {
        activation,
        error: e,
        angle_error: a,
        reached,
        reference: None,
    }
}
