//! Arm tasks: joint limits, the least altitude (of the tool, or of the vehicle),
//! manipulability, and the stop of every control variable.

use nalgebra::{SMatrix, SVector};
use tandem_robots::panda::PandaFrame;
use tandem_tpik::bell::{decreasing, increasing};
use tandem_tpik::Solver;

use crate::model::{Kind, RobotModel};
use crate::tasks::level::{clamp, level, Outcome};
use crate::tasks::vehicle::vehicle_of;
use crate::view::{RobotView, View};

/// `mu = sqrt(det(J J^T))` of the arm alone (base axes; invariant to the base rotation).
fn manipulability(model: &RobotModel, q: &SVector<f64, 7>) -> f64 {
    let j = match model {
        RobotModel::Panda(p) => p.jacobian_in_base(q, PandaFrame::Tool).1,
        RobotModel::Uvms(u) => u.arm.jacobian(q).1,
    };
    (j * j.transpose()).determinant().max(0.0).sqrt()
}

/// [`Kind::JointLimits`]: every joint away from its limits by `buffer` (rad).
pub(super) fn joint_limits<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    buffer: f64,
    gain: f64,
    saturation: f64,
) -> Outcome {
    let (qmin, qmax) = rv.model.joint_limits();
    let mut a = SVector::<f64, 7>::zeros();
    let mut x = SVector::<f64, 7>::zeros();
    let mut margin = f64::INFINITY;
    for i in 0..7 {
        let q = rv.q[i];
        a[i] = decreasing(qmin[i], qmin[i] + buffer, 0.0, 1.0, q)
            + increasing(qmax[i] - buffer, qmax[i], 0.0, 1.0, q);
        let mid = 0.5 * (qmin[i] + qmax[i]);
        let toward = if q <= mid {
            qmin[i] + buffer
        } else {
            qmax[i] - buffer
        };
        x[i] = clamp(gain * (toward - q), saturation);
        margin = margin.min(q - qmin[i]).min(qmax[i] - q);
    }
    let mut j = SMatrix::<f64, 7, N>::zeros();
    j.fixed_view_mut::<7, 7>(0, rv.offset).fill_with_identity();
    let activation = level(stack, factor, a, &j, &x);
    Outcome {
        activation,
        error: margin,
        reached: margin >= 0.0,
        ..Outcome::default()
    }
}

/// [`Kind::MinAltitude`]: the vehicle above the seabed, or the tool above the table.
pub(super) fn min_altitude<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    view: &View<N>,
    rv: &RobotView<N>,
    kind: &Kind,
) -> Outcome {
    let Kind::MinAltitude {
        vehicle,
        min,
        band,
        target,
        gain,
        saturation,
    } = kind
    else {
        unreachable!("min_altitude of another kind");
    };
    let (altitude, j) = if *vehicle {
        let v = vehicle_of(rv);
        let mut j = SMatrix::<f64, 1, N>::zeros();
        // d(altitude)/dt = e_z . (wRv v)
        j.fixed_view_mut::<1, 3>(0, rv.offset + 7)
            .copy_from(&v.rotation.fixed_rows::<1>(2));
        (v.altitude, j)
    } else {
        (
            rv.tool.translation.vector.z - view.table_z,
            rv.tool_jacobian.fixed_rows::<1>(5).into_owned(),
        )
    };
    let a = SVector::<f64, 1>::new(decreasing(*min, min + band, 0.0, 1.0, altitude));
    let x = SVector::<f64, 1>::new(clamp(gain * (target - altitude), *saturation));
    let activation = level(stack, factor, a, &j, &x);
    Outcome {
        activation,
        error: altitude,
        reached: altitude >= *min,
        ..Outcome::default()
    }
}

/// [`Kind::Manipulability`]: the arm's manipulability above `min`.
pub(super) fn manipulability_task<const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    rv: &RobotView<N>,
    min: f64,
    band: f64,
    gain: f64,
) -> Outcome {
    let mu = manipulability(&rv.model, &rv.q);
    let a = decreasing(min, min + band, 0.0, 1.0, mu);
    let mut act = 0.0;
    if a * factor > 0.0 {
        // d(mu)/dq by central differences: the analytic one needs the kinematic Hessian.
        let h = 1e-6;
        let mut j = SMatrix::<f64, 1, N>::zeros();
        for k in 0..7 {
            let mut qp = rv.q;
            let mut qm = rv.q;
            qp[k] += h;
            qm[k] -= h;
            j[(0, rv.offset + k)] =
                (manipulability(&rv.model, &qp) - manipulability(&rv.model, &qm)) / (2.0 * h);
        }
        let x = SVector::<f64, 1>::new(gain * (min + band - mu));
        act = level(stack, factor, SVector::<f64, 1>::new(a), &j, &x);
    }
    Outcome {
        activation: act,
        error: mu,
        reached: mu >= min,
        ..Outcome::default()
    }
}

pub(super) fn stop_level<const R: usize, const N: usize>(
    stack: &mut impl Solver<N>,
    factor: f64,
    off: usize,
) -> f64 {
    let mut j = SMatrix::<f64, R, N>::zeros();
    j.fixed_view_mut::<R, R>(0, off).fill_with_identity();
    level(
        stack,
        factor,
        SVector::<f64, R>::repeat(1.0),
        &j,
        &SVector::<f64, R>::zeros(),
    )
}
