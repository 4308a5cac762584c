//! Cooperation: the rigid grasp of two arms under one controller, and the cooperative
//! velocity the coordinator asks of each arm.

use nalgebra::SVector;
use tandem_robots::frames::cartesian_error;
use tandem_tpik::Solver;

use crate::model::{Kind, SaturationNorm};
use crate::tasks::level::{level, Outcome, Twist};
use crate::tasks::pose::pose_reference;
use crate::view::{RobotView, View};

/// [`Kind::RigidGrasp`]: both arms move the object alike (nothing until both hold it).
pub(super) fn rigid_grasp<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    view: &View<N>,
    rv: &RobotView<N>,
    kind: &Kind,
) -> Outcome {
    let Kind::RigidGrasp {
        other,
        stress_gain,
        scale,
        tolerance,
    } = kind
    else {
        unreachable!("rigid_grasp of another kind");
    };
    let other = view.robot(*other);
    match (&rv.object, &other.object) {
        (Some(a), Some(b)) => {
            let j = (a.jacobian - b.jacobian) * *scale;
            let (ang, lin) = cartesian_error(&a.pose, &b.pose);
            let x = pose_reference(
                &ang,
                &lin,
                *stress_gain,
                f64::INFINITY,
                SaturationNorm::Euclidean,
            ) * *scale;
            let act = level(stack, factor, Twist::repeat(1.0), &j, &x);
            let reached = lin.norm() < tolerance.position && ang.norm() < tolerance.angle;
            Outcome {
                activation: act,
                error: lin.norm(),
                angle_error: ang.norm(),
                reached,
                ..Outcome::default()
            }
        }
        _ => Outcome::default(),
    }
}

/// Applies the cooperative-velocity level (`A = I`, `J = s J_o`, `xdot = s xtilde`, `s` the
/// constraint scale) for robot `robot`; false when the robot holds no object.
pub fn apply_cooperative_velocity<const N: usize>(
    view: &View<N>,
    robot: usize,
    xtilde: &Twist,
    scale: f64,
    stack: &mut impl Solver<N>,
) -> bool {
    match &view.robot(robot).object {
        Some(o) => {
            // Scaling an equality level by `scale` keeps its solutions and moves its Gram
            // eigenvalues (scale^2 sigma^2) out of the damped band.
            stack.level(
                &Twist::repeat(1.0),
                &(o.jacobian * scale),
                &(xtilde * scale),
            );
            true
        }
        None => false,
    }
}

/// A robot's object twist from its controls, `J_o ydot`.
pub fn object_twist<const N: usize>(rv: &RobotView<N>, ydot: &SVector<f64, N>) -> Option<Twist> {
    rv.object.as_ref().map(|o| o.jacobian * ydot)
}
