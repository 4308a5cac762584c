//! Vehicle tasks: the UVMS's attitude, heading, altitude, position and orientation, and
//! its distance to the nodule.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use tandem_robots::frames::{cartesian_error, reduced_versor_lemma, saturate, skew};
use tandem_tpik::bell::increasing;
use tandem_tpik::Solver;

use crate::model::{HeadingTarget, Kind, PosePart};
use crate::tasks::level::{clamp, level, vehicle_block, Outcome};
use crate::view::{RobotView, VehicleView};

/// The vehicle of a vehicle task's robot (the config checked that it has one).
pub(super) fn vehicle_of<const N: usize>(rv: &RobotView<N>) -> &VehicleView {
    rv.vehicle
        .as_ref()
        .expect("validated: vehicle task on a uvms")
}

/// [`Kind::HorizontalAttitude`]: the vehicle's z axis toward the world's.
pub(super) fn horizontal_attitude<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    activation: &[f64; 2],
    gain: f64,
    saturation: f64,
) -> Outcome {
    let v = vehicle_of(rv);
    let kv: Vector3<f64> = v.rotation.column(2).into_owned();
    let rho = reduced_versor_lemma(&Vector3::z(), &kv);
    let theta = rho.norm();
    let a = SVector::<f64, 1>::new(increasing(activation[0], activation[1], 0.0, 1.0, theta));
    let mut j = SMatrix::<f64, 1, N>::zeros();
    if theta > 1e-12 {
        // d(theta)/dt = n . w_world, n the axis turning world z into vehicle z.
        let n = rho / theta;
        j.fixed_view_mut::<1, 3>(0, rv.offset + 10)
            .copy_from(&(n.transpose() * v.rotation));
    }
    let x = SVector::<f64, 1>::new(clamp(-gain * theta, saturation));
    let act = level(stack, factor, a, &j, &x);
    Outcome {
        activation: act,
        error: theta,
        angle_error: theta,
        reached: theta < activation[0],
        ..Outcome::default()
    }
}

/// [`Kind::Heading`]: the vehicle's x axis toward its horizontal target direction.
pub(super) fn heading<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    kind: &Kind,
) -> Outcome {
    let Kind::Heading {
        target,
        activation,
        gain,
        saturation,
        angle_tolerance,
    } = kind
    else {
        unreachable!("heading of another kind");
    };
    let v = vehicle_of(rv);
    let (rho, j) = heading_jacobian::<N>(v, rv.offset, target);
    let theta = rho.norm();
    let a = activation.map_or(1.0, |r| increasing(r[0], r[1], 0.0, 1.0, theta));
    let x = saturate(&(-rho * *gain), *saturation);
    let act = level(stack, factor, SVector::<f64, 3>::repeat(a), &j, &x);
    Outcome {
        activation: act,
        error: theta,
        angle_error: theta,
        reached: theta < *angle_tolerance,
        ..Outcome::default()
    }
}

/// [`Kind::DistanceToNodule`]: the arm base horizontally within reach of the nodule.
pub(super) fn distance_to_nodule<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    kind: &Kind,
) -> Outcome {
    let Kind::DistanceToNodule {
        point,
        target,
        band,
        gain,
        saturation,
    } = kind
    else {
        unreachable!("distance_to_nodule of another kind");
    };
    let off = rv.offset;
    let v = vehicle_of(rv);
    let p = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0)); // I - k k^T
    let d1 = p * (point - v.arm_base);
    let dist = d1.norm();
    let a = increasing(target - band, *target, 0.0, 1.0, dist);
    // Pull to the inner edge of the band, where the task switches itself off.
    let inner = target - band;
    let t_bar = if dist > 1e-12 {
        d1 * (inner / dist)
    } else {
        Vector3::zeros()
    };
    let x = saturate(&((t_bar - d1) * *gain), *saturation);
    // d1' = -(I - kk^T)(wRv v + (wRv w) x (wRv r_b)) = -(I-kk^T) R v + (I-kk^T) R [r_b x] w
    let pr = p * v.rotation;
    let mut j = vehicle_block::<N>(off, &(-pr), false);
    j += vehicle_block::<N>(off, &(pr * skew(&v.mount)), true);
    let act = level(stack, factor, SVector::<f64, 3>::repeat(a), &j, &x);
    Outcome {
        activation: act,
        error: dist,
        reached: dist <= *target,
        ..Outcome::default()
    }
}

/// [`Kind::Altitude`]: the vehicle at `target` (m) above the seabed.
pub(super) fn altitude<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    target: f64,
    gain: f64,
    saturation: f64,
    tolerance: f64,
) -> Outcome {
    let v = vehicle_of(rv);
    let mut j = SMatrix::<f64, 1, N>::zeros();
    j.fixed_view_mut::<1, 3>(0, rv.offset + 7)
        .copy_from(&v.rotation.fixed_rows::<1>(2));
    let err = v.altitude - target;
    let x = SVector::<f64, 1>::new(clamp(-gain * err, saturation));
    let act = level(stack, factor, SVector::<f64, 1>::new(1.0), &j, &x);
    Outcome {
        activation: act,
        error: err,
        reached: err.abs() < tolerance,
        ..Outcome::default()
    }
}

/// [`Kind::VehiclePose`]: the vehicle's position or orientation toward its goal.
pub(super) fn vehicle_pose<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    kind: &Kind,
) -> Outcome {
    let Kind::VehiclePose {
        goal,
        part,
        gain,
        saturation,
        tolerance,
    } = kind
    else {
        unreachable!("vehicle_pose of another kind");
    };
    let off = rv.offset;
    let v = vehicle_of(rv);
    let (ang, lin) = cartesian_error(&v.pose.isometry(), goal);
    let (e, j) = match part {
        PosePart::Orientation => (ang, vehicle_block::<N>(off, &v.rotation, true)),
        _ => (lin, vehicle_block::<N>(off, &v.rotation, false)),
    };
    let x = saturate(&(e * *gain), *saturation);
    let act = level(stack, factor, SVector::<f64, 3>::repeat(1.0), &j, &x);
    let reached = match part {
        PosePart::Orientation => ang.norm() < tolerance.angle,
        _ => lin.norm() < tolerance.position,
    };
    Outcome {
        activation: act,
        error: lin.norm(),
        angle_error: ang.norm(),
        reached,
        ..Outcome::default()
    }
}

/// Misalignment `rho = theta n` (reduced versor lemma) from the vehicle x axis `a = i_v` to
/// the horizontal target direction `b = n_d`, and its Jacobian `d rho / dt = J ydot` (world
/// frame):
///
/// `rho' = n n^T (w_b - w_a) + theta/sin(theta) (I - n n^T) ([b x][a x] w_a - [a x][b x] w_b)`
///
/// with `w_a = wRv w` the vehicle's angular velocity and, toward a point,
/// `w_b = -(1/|d1|^2) [d1 x] (I - k k^T) wRv v` the rate at which the horizontal direction
/// to the point turns as the vehicle moves (the report's derivation). The report writes
/// the `w_b` term with the `w_a` structure (`[b x][a x]`); that is exact for `w_a` only,
/// and finite differences (`missions/tests/task_jacobians.rs`) confirm this form.
pub fn heading_jacobian<const N: usize>(
    v: &VehicleView,
    off: usize,
    target: &HeadingTarget,
) -> (Vector3<f64>, SMatrix<f64, 3, N>) {
    let a: Vector3<f64> = v.rotation.column(0).into_owned();
    let horizontal = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0));
    let (b, d1) = match target {
        HeadingTarget::Point(p) => {
            let d1 = horizontal * (p - v.pose.position);
            (d1.normalize(), Some(d1))
        }
        HeadingTarget::Yaw(yaw) => (Vector3::new(yaw.cos(), yaw.sin(), 0.0), None),
    };
    let rho = reduced_versor_lemma(&a, &b);
    let theta = rho.norm();
    // Coefficients of w_a and w_b; at theta -> 0 both tend to -+(I - a a^T).
    let (ka, kb) = if theta < 1e-9 {
        let p = Matrix3::identity() - a * a.transpose();
        (-p, p)
    } else {
        let n = rho / theta;
        let nnt = n * n.transpose();
        let side = (theta / theta.sin()) * (Matrix3::identity() - nnt);
        (
            -nnt + side * skew(&b) * skew(&a),
            nnt - side * skew(&a) * skew(&b),
        )
    };
    let mut j = vehicle_block::<N>(off, &(ka * v.rotation), true);
    if let Some(d1) = d1 {
        let lin = -(1.0 / d1.norm_squared()) * kb * skew(&d1) * horizontal * v.rotation;
        j += vehicle_block::<N>(off, &lin, false);
    }
    (rho, j)
}
