//! Rotations, orientation errors and small helpers shared by the robot models.
//!
//! All vectors are expressed in the frame stated per function; rotation vectors
//! `rho = theta * n` are axis-angle vectors (axis `n` unit, `theta` in radians).

use nalgebra::{Isometry3, Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Skew-symmetric cross-product matrix `[v x]`, so that `skew(v) * u == v.cross(u)`.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Elementary rotation about the x axis by `a` radians.
#[inline]
pub fn rot_x(a: f64) -> Rotation3<f64> {
    let (s, c) = a.sin_cos();
    Rotation3::from_matrix_unchecked(Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c))
}

/// Elementary rotation about the y axis by `a` radians.
#[inline]
pub fn rot_y(a: f64) -> Rotation3<f64> {
    let (s, c) = a.sin_cos();
    Rotation3::from_matrix_unchecked(Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c))
}

/// Elementary rotation about the z axis by `a` radians.
#[inline]
pub fn rot_z(a: f64) -> Rotation3<f64> {
    let (s, c) = a.sin_cos();
    Rotation3::from_matrix_unchecked(Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0))
}

/// Rotation from roll-pitch-yaw `rpy = [roll, pitch, yaw]`:
/// `R = Rz(yaw) Ry(pitch) Rx(roll)` (ZYX, fixed-axis XYZ). `R` maps body to parent axes.
#[inline]
pub fn rpy_rotation(rpy: &Vector3<f64>) -> Rotation3<f64> {
    let (sr, cr) = rpy.x.sin_cos();
    let (sp, cp) = rpy.y.sin_cos();
    let (sy, cy) = rpy.z.sin_cos();
    Rotation3::from_matrix_unchecked(Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    ))
}

/// Inverse of [`rpy_rotation`]: `[roll, pitch, yaw]` with `R = Rz(yaw) Ry(pitch) Rx(roll)`,
/// pitch in `[-pi/2, pi/2]`, roll and yaw in `(-pi, pi]`. At pitch `= +-pi/2` (gimbal lock)
/// roll is set to 0 and the yaw absorbs the remaining rotation.
pub fn rotation_rpy(r: &Rotation3<f64>) -> Vector3<f64> {
    let m = r.matrix();
    let cp = m[(2, 1)].hypot(m[(2, 2)]);
    let pitch = (-m[(2, 0)]).atan2(cp);
    if cp > 1e-12 {
        Vector3::new(
            m[(2, 1)].atan2(m[(2, 2)]),
            pitch,
            m[(1, 0)].atan2(m[(0, 0)]),
        )
    } else {
        // Gimbal lock: only yaw -/+ roll is defined; take roll = 0.
        Vector3::new(0.0, pitch, (-m[(0, 1)]).atan2(m[(1, 1)]))
    }
}

/// Versor lemma: the rotation vector `rho = theta * n` (in the common parent/world axes of
/// `from` and `to`) such that `to = exp([rho x]) * from`, i.e. `rho = log(to * from^T)`,
/// with `theta` in `[0, pi]`. Robust near `theta = pi` (goes through a unit quaternion).
#[inline]
pub fn versor_lemma(from: &Rotation3<f64>, to: &Rotation3<f64>) -> Vector3<f64> {
    let delta = to * from.transpose();
    UnitQuaternion::from_rotation_matrix(&delta).scaled_axis()
}

/// Reduced versor lemma: misalignment vector `theta * n` that rotates unit vector `a` onto
/// unit vector `b`, with `n = a x b / |a x b|` and `theta = atan2(|a x b|, a . b)`
/// (same axes as `a` and `b`). Zero when `a` and `b` are parallel; when they are exactly
/// anti-parallel the axis is an arbitrary unit vector orthogonal to `a` and `theta = pi`.
pub fn reduced_versor_lemma(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let c = a.cross(b);
    let s = c.norm();
    let d = a.dot(b);
    if s > 1e-12 {
        c * (s.atan2(d) / s)
    } else if d >= 0.0 {
        Vector3::zeros()
    } else {
        // Anti-parallel: any axis orthogonal to `a` works; pick a stable one.
        let helper = if a.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let n = a.cross(&helper);
        n * (std::f64::consts::PI / n.norm())
    }
}

/// Cartesian pose error of `current` toward `goal` (both world poses), in world axes:
/// `(angular, linear)` with `angular = versor_lemma(current rotation, goal rotation)` and
/// `linear = goal origin - current origin`.
pub fn cartesian_error(
    current: &Isometry3<f64>,
    goal: &Isometry3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let angular = (goal.rotation * current.rotation.inverse()).scaled_axis();
    let linear = goal.translation.vector - current.translation.vector;
    (angular, linear)
}

/// `v` scaled down to norm `max_norm` if it is longer, unchanged otherwise
/// (`max_norm >= 0`).
#[inline]
pub fn saturate(v: &Vector3<f64>, max_norm: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max_norm && n > 0.0 {
        v * (max_norm / n)
    } else {
        *v
    }
}

/// Rotation `exp([rho x])` for a rotation vector `rho = theta * n`.
#[inline]
pub fn exp_rotation(rho: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::new(*rho)
}

/// Rotation vector `log(R)` (`theta` in `[0, pi]`), robust near `theta = pi`.
#[inline]
pub fn log_rotation(r: &Rotation3<f64>) -> Vector3<f64> {
    UnitQuaternion::from_rotation_matrix(r).scaled_axis()
}
