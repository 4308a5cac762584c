//! Robust 7-DOF arm (the UVMS manipulator): product-of-exponentials kinematics.
//!
//! Everything is in the arm base frame. At `q = 0` the end-effector frame is the base
//! frame translated by [`ROBUST_HOME_POSITION`]; joint `i` rotates about a fixed base axis
//! (`z` or `y` at `q = 0`) through a point of the table in docs/MATH.md. The end-effector is the
//! tool. Jacobians: rows `[w; v]` in base axes, columns the 7 joint rates.

use nalgebra::{Isometry3, Matrix3, SVector, Vector3};

use crate::panda::isometry_from;
use crate::Jacobian;

/// Lower joint limits (rad).
pub const ROBUST_Q_MIN: [f64; 7] = [-2.9, -1.6, -2.9, -2.95, -2.9, -1.65, -2.8];
/// Upper joint limits (rad).
pub const ROBUST_Q_MAX: [f64; 7] = [2.9, 1.65, 2.9, 0.01, 2.9, 1.25, 2.8];
/// Arm start configuration of the `uvms_nodule` mission (rad).
pub const ROBUST_START_Q: [f64; 7] = [
    -0.0031,
    0.0,
    0.0128,
    -1.2460,
    0.0137,
    0.0853,
    -std::f64::consts::FRAC_PI_2,
];
/// End-effector origin in the base frame at `q = 0` (m); the rotation there is identity.
pub const ROBUST_HOME_POSITION: [f64; 3] = [-0.1455, 0.0, 1.2665];

/// Axis of a Robust joint at `q = 0`, in base axes.
#[derive(Clone, Copy)]
enum Axis {
    Y,
    Z,
}

/// Joint axes and one point on each (base frame, `q = 0`).
const ROBUST_JOINTS: [(Axis, [f64; 3]); 7] = [
    (Axis::Z, [0.0, 0.0, 0.0]),
    (Axis::Y, [0.0, 0.0, 0.283]),
    (Axis::Z, [0.0, 0.0, 0.0]),
    (Axis::Y, [-0.1455, 0.0, 0.7145]),
    (Axis::Z, [-0.1455, 0.0, 0.0]),
    (Axis::Y, [-0.1455, 0.0, 1.1345]),
    (Axis::Z, [-0.1455, 0.0, 0.0]),
];

/// The Robust arm with its joint limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustArm {
    /// Lower joint limits (rad).
    pub q_min: SVector<f64, 7>,
    /// Upper joint limits (rad).
    pub q_max: SVector<f64, 7>,
}

impl Default for RobustArm {
    /// Limits of docs/MATH.md, section Robots.
    fn default() -> Self {
        Self {
            q_min: SVector::from(ROBUST_Q_MIN),
            q_max: SVector::from(ROBUST_Q_MAX),
        }
    }
}

/// Result of one pass over the joints, base axes.
pub(crate) struct RobustChain {
    /// Current joint axes (unit).
    pub axes: [Vector3<f64>; 7],
    /// Current points on the joint axes.
    pub points: [Vector3<f64>; 7],
    /// End-effector rotation.
    pub rotation: Matrix3<f64>,
    /// End-effector origin.
    pub position: Vector3<f64>,
}

/// Product of exponentials, one pass, no allocation. `G = exp(xi_1 q_1) ... exp(xi_7 q_7)`
/// kept as columns `(x, y, z)` of its rotation and its translation `t`. `visit(i, axes, p,
/// axis)` gets joint `i`'s frame after its rotation (origin `p` on its axis) and its axis.
#[inline]
fn robust_walk(
    q: &SVector<f64, 7>,
    mut visit: impl FnMut(usize, [&Vector3<f64>; 3], &Vector3<f64>, &Vector3<f64>),
) -> ([Vector3<f64>; 3], Vector3<f64>) {
    let mut x = Vector3::x();
    let mut y = Vector3::y();
    let mut z = Vector3::z();
    let mut t = Vector3::zeros();
    for (i, (axis, point)) in ROBUST_JOINTS.iter().enumerate() {
        let p0 = Vector3::from(*point);
        // Current axis and point: G_{i-1} applied to the home ones.
        let p = x * p0.x + y * p0.y + z * p0.z + t;
        let (s, c) = q[i].sin_cos();
        let turned = match axis {
            Axis::Z => {
                let nx = x * c + y * s;
                y = y * c - x * s;
                x = nx;
                z
            }
            Axis::Y => {
                let nx = x * c - z * s;
                z = x * s + z * c;
                x = nx;
                y
            }
        };
        visit(i, [&x, &y, &z], &p, &turned);
        t = p - (x * p0.x + y * p0.y + z * p0.z);
    }
    ([x, y, z], t)
}

/// The chain's axes, points and end pose.
#[inline]
pub(crate) fn robust_chain(q: &SVector<f64, 7>) -> RobustChain {
    let mut axes = [Vector3::zeros(); 7];
    let mut points = [Vector3::zeros(); 7];
    let ([x, y, z], t) = robust_walk(q, |i, _, p, axis| {
        axes[i] = *axis;
        points[i] = *p;
    });
    let m = Vector3::from(ROBUST_HOME_POSITION);
    RobustChain {
        axes,
        points,
        rotation: Matrix3::from_columns(&[x, y, z]),
        position: x * m.x + y * m.y + z * m.z + t,
    }
}

impl RobustArm {
    /// End-effector pose in the arm base frame (`bTe`) at joint angles `q`.
    pub fn pose(&self, q: &SVector<f64, 7>) -> Isometry3<f64> {
        let ch = robust_chain(q);
        isometry_from(&ch.rotation, &ch.position)
    }

    /// The frame of each joint after its rotation, in the arm base frame (origin on the
    /// joint's axis): the links the 3D view draws.
    pub fn links(&self, q: &SVector<f64, 7>) -> [Isometry3<f64>; 7] {
        let mut links = [Isometry3::identity(); 7];
        robust_walk(q, |i, [x, y, z], p, _| {
            links[i] = isometry_from(&Matrix3::from_columns(&[*x, *y, *z]), p);
        });
        links
    }

    /// End-effector pose (`bTe`) and geometric Jacobian in base axes: rows `[w; v]`
    /// (angular velocity; linear velocity of the end-effector origin), columns the joint
    /// rates. Column `i` is `[w_i; w_i x (p - r_i)]` with `w_i`, `r_i` the current axis and
    /// a point on it.
    pub fn jacobian(&self, q: &SVector<f64, 7>) -> (Isometry3<f64>, Jacobian<7>) {
        let ch = robust_chain(q);
        (
            isometry_from(&ch.rotation, &ch.position),
            chain_jacobian(&ch),
        )
    }

    /// `true` when every joint of `q` is within `[q_min, q_max]`.
    pub fn within_limits(&self, q: &SVector<f64, 7>) -> bool {
        q.iter()
            .zip(self.q_min.iter().zip(self.q_max.iter()))
            .all(|(qi, (lo, hi))| qi >= lo && qi <= hi)
    }
}

/// Jacobian (base axes, `[w; v]` rows) from a computed chain.
#[inline]
pub(crate) fn chain_jacobian(ch: &RobustChain) -> Jacobian<7> {
    let mut j = Jacobian::<7>::zeros();
    for (i, (w, r)) in ch.axes.iter().zip(ch.points.iter()).enumerate() {
        let v = w.cross(&(ch.position - r));
        j.fixed_view_mut::<3, 1>(0, i).copy_from(w);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&v);
    }
    j
}
