//! Underwater vehicle-manipulator system: a free-floating vehicle carrying the Robust arm.
//!
//! Control vector (13): `ydot = [qdot (7); v (3); w (3)]`, where `v` and `w` are the vehicle
//! linear and angular velocity expressed in the vehicle (body) frame. World z is up.
//! Jacobians: rows `[w; v]` of the tool twist in world axes, columns the 13 controls.

use nalgebra::{Isometry3, Matrix3, SVector, Translation3, UnitQuaternion, Vector3};

use crate::frames::{rpy_rotation, skew};
use crate::panda::isometry_from;
use crate::robust::{chain_jacobian, robust_chain, RobustArm};
use crate::Jacobian;

/// Number of UVMS control variables: 7 arm joints, then vehicle `v` (3) and `w` (3).
pub const UVMS_DOF: usize = 13;
/// Translation of the arm base in the vehicle frame (m); the mount rotation is `Rz(pi)`.
pub const UVMS_MOUNT_TRANSLATION: [f64; 3] = [0.85, 0.0, -0.42];

/// Vehicle pose in the world: `position` of the vehicle origin (world, m) and
/// `rpy = [roll, pitch, yaw]` (rad), with `wRv = Rz(yaw) Ry(pitch) Rx(roll)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehiclePose {
    /// Vehicle origin in world coordinates (m).
    pub position: Vector3<f64>,
    /// Roll, pitch, yaw (rad), ZYX convention.
    pub rpy: Vector3<f64>,
}

impl VehiclePose {
    /// Vehicle pose `wTv` (maps vehicle coordinates to world), `R = rpy_rotation(rpy)`.
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(self.position),
            UnitQuaternion::from_euler_angles(self.rpy.x, self.rpy.y, self.rpy.z),
        )
    }

    /// From `eta = [x, y, z, roll, pitch, yaw]` (world position, ZYX angles).
    pub fn from_eta(eta: [f64; 6]) -> Self {
        Self {
            position: Vector3::new(eta[0], eta[1], eta[2]),
            rpy: Vector3::new(eta[3], eta[4], eta[5]),
        }
    }

    /// As `eta = [x, y, z, roll, pitch, yaw]`.
    pub fn eta(&self) -> [f64; 6] {
        [
            self.position.x,
            self.position.y,
            self.position.z,
            self.rpy.x,
            self.rpy.y,
            self.rpy.z,
        ]
    }

    /// Rotation matrix `wRv`.
    pub fn rotation_matrix(&self) -> Matrix3<f64> {
        *rpy_rotation(&self.rpy).matrix()
    }
}

/// Roll-pitch-yaw rates from the body angular velocity `w_body = [p, q, r]` (vehicle
/// axes), ZYX map `E(rpy)^-1`:
/// `roll' = p + tan(pitch)(sin(roll) q + cos(roll) r)`, `pitch' = cos(roll) q - sin(roll) r`,
/// `yaw' = (sin(roll) q + cos(roll) r) / cos(pitch)`. Singular at pitch `= +-pi/2`.
pub fn rpy_rates(rpy: &Vector3<f64>, w_body: &Vector3<f64>) -> Vector3<f64> {
    let (sr, cr) = rpy.x.sin_cos();
    let (sp, cp) = rpy.y.sin_cos();
    let a = sr * w_body.y + cr * w_body.z;
    Vector3::new(
        w_body.x + sp / cp * a,
        cr * w_body.y - sr * w_body.z,
        a / cp,
    )
}

/// One explicit-Euler step of the vehicle: `position += R(rpy) v_body dt`,
/// `rpy += rpy_rates(rpy, w_body) dt` (`v_body`, `w_body` in vehicle axes, `dt` in s).
/// The angles are not wrapped.
pub fn integrate_vehicle(
    pose: &VehiclePose,
    v_body: &Vector3<f64>,
    w_body: &Vector3<f64>,
    dt: f64,
) -> VehiclePose {
    let r = rpy_rotation(&pose.rpy);
    VehiclePose {
        position: pose.position + r * v_body * dt,
        rpy: pose.rpy + rpy_rates(&pose.rpy, w_body) * dt,
    }
}

/// The vehicle-manipulator system: the Robust arm mounted on the vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uvms {
    /// The arm (its limits).
    pub arm: RobustArm,
    /// Pose of the arm base in the vehicle frame (`vTb`); default `Rz(pi)` with
    /// translation [`UVMS_MOUNT_TRANSLATION`].
    pub mount: Isometry3<f64>,
}

impl Default for Uvms {
    /// Default arm, mount `vTb = Rz(pi)`, translation `[0.85, 0, -0.42]`.
    fn default() -> Self {
        Self {
            arm: RobustArm::default(),
            mount: Isometry3::from_parts(
                Translation3::from(Vector3::from(UVMS_MOUNT_TRANSLATION)),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
            ),
        }
    }
}

impl Uvms {
    /// Tool (= arm end-effector) pose in the vehicle frame (`vTt`).
    pub fn tool_pose_in_vehicle(&self, q: &SVector<f64, 7>) -> Isometry3<f64> {
        self.mount * self.arm.pose(q)
    }

    /// Tool pose in the world (`wTt = wTv vTb bTt`).
    pub fn tool_pose(&self, q: &SVector<f64, 7>, vehicle: &VehiclePose) -> Isometry3<f64> {
        vehicle.isometry() * self.tool_pose_in_vehicle(q)
    }

    /// Arm base pose in the world (`wTb = wTv vTb`).
    pub fn arm_base_pose(&self, vehicle: &VehiclePose) -> Isometry3<f64> {
        vehicle.isometry() * self.mount
    }

    /// Arm base origin in world coordinates.
    pub fn arm_base_position(&self, vehicle: &VehiclePose) -> Vector3<f64> {
        vehicle.position + rpy_rotation(&vehicle.rpy) * self.mount.translation.vector
    }

    /// Tool pose in the world (`wTt`) and the tool Jacobian in world axes: rows `[w; v]`
    /// of the tool twist (linear velocity of the tool origin), columns `0..7` arm joint
    /// rates, `7..10` vehicle linear velocity and `10..13` vehicle angular velocity, both in
    /// vehicle axes. In vehicle axes the vehicle block is `[0 I; I -[vTt_p x]]`; all rows are
    /// then rotated to world by `wRv`.
    pub fn tool_jacobian(
        &self,
        q: &SVector<f64, 7>,
        vehicle: &VehiclePose,
    ) -> (Isometry3<f64>, Jacobian<13>) {
        let ch = robust_chain(q);
        let ja = chain_jacobian(&ch);
        let rm = self.mount.rotation.to_rotation_matrix();
        let rm = rm.matrix();
        let rv = vehicle.rotation_matrix();
        // Tool in the vehicle frame.
        let r_vt = rm * ch.rotation;
        let p_vt = rm * ch.position + self.mount.translation.vector;
        // Arm block: base axes -> world axes in one rotation.
        let rwb = rv * rm;
        let mut j = Jacobian::<13>::zeros();
        j.fixed_view_mut::<3, 7>(0, 0)
            .copy_from(&(rwb * ja.fixed_view::<3, 7>(0, 0)));
        j.fixed_view_mut::<3, 7>(3, 0)
            .copy_from(&(rwb * ja.fixed_view::<3, 7>(3, 0)));
        // Vehicle block, rotated to world: [0 R; R -R[p x]].
        j.fixed_view_mut::<3, 3>(0, 10).copy_from(&rv);
        j.fixed_view_mut::<3, 3>(3, 7).copy_from(&rv);
        j.fixed_view_mut::<3, 3>(3, 10)
            .copy_from(&(-(rv * skew(&p_vt))));
        let r_wt = rv * r_vt;
        let p_wt = rv * p_vt + vehicle.position;
        (isometry_from(&r_wt, &p_wt), j)
    }
}
