//! Franka Emika Panda: forward kinematics and geometric Jacobians.
//!
//! Modified DH (Craig): `T_i = Rx(alpha_i) Tx(a_i) Rz(q_i) Tz(d_i)`, base frame = DH frame 0.
//! Joint `i` rotates about the z axis of DH frame `i`. Frames:
//! * [`PandaFrame::Link7`]: DH frame 7;
//! * [`PandaFrame::Flange`]: link 7 translated 0.107 m along its z (URDF `panda_link8`);
//! * [`PandaFrame::Tool`]: flange composed with [`Panda::tool`] (default: the Franka Hand
//!   TCP, `panda_hand_tcp`).
//!
//! Jacobians follow the crate convention: rows `[w; v]`, columns the 7 joint rates.

use nalgebra::{Isometry3, Matrix3, SVector, Translation3, UnitQuaternion, Vector3};

use crate::Jacobian;

/// Number of Panda joints.
pub const PANDA_DOF: usize = 7;

/// Lower joint limits (rad).
pub const PANDA_Q_MIN: [f64; 7] = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];
/// Upper joint limits (rad).
pub const PANDA_Q_MAX: [f64; 7] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
/// Joint speed limits, absolute value (rad/s).
pub const PANDA_QDOT_MAX: [f64; 7] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
/// Start pose of both arms in the missions (rad).
pub const PANDA_START_Q: [f64; 7] = [
    0.0167305, -0.762614, -0.0207622, -2.34352, -0.0305686, 1.53975, 0.753872,
];
/// Offset of the flange from the link-7 origin along link-7 z (m).
pub const PANDA_FLANGE_OFFSET: f64 = 0.107;
/// Offset of the Franka Hand TCP from the flange along flange z (m).
pub const PANDA_HAND_TCP_OFFSET: f64 = 0.1034;

/// One modified-DH row: link length `a`, offset `d`, and `cos`/`sin` of the twist `alpha`.
struct DhRow {
    a: f64,
    d: f64,
    cos_alpha: f64,
    sin_alpha: f64,
}

/// The DH table (alpha in {0, +-pi/2}, so its cosine and sine are exact).
const PANDA_DH: [DhRow; 7] = [
    DhRow {
        a: 0.0,
        d: 0.333,
        cos_alpha: 1.0,
        sin_alpha: 0.0,
    },
    DhRow {
        a: 0.0,
        d: 0.0,
        cos_alpha: 0.0,
        sin_alpha: -1.0,
    },
    DhRow {
        a: 0.0,
        d: 0.316,
        cos_alpha: 0.0,
        sin_alpha: 1.0,
    },
    DhRow {
        a: 0.0825,
        d: 0.0,
        cos_alpha: 0.0,
        sin_alpha: 1.0,
    },
    DhRow {
        a: -0.0825,
        d: 0.384,
        cos_alpha: 0.0,
        sin_alpha: -1.0,
    },
    DhRow {
        a: 0.0,
        d: 0.0,
        cos_alpha: 0.0,
        sin_alpha: 1.0,
    },
    DhRow {
        a: 0.088,
        d: 0.0,
        cos_alpha: 0.0,
        sin_alpha: 1.0,
    },
];

/// A frame on the Panda whose pose or Jacobian is wanted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PandaFrame {
    /// DH frame 7 (origin on the joint-7 axis).
    Link7,
    /// Flange: link 7 translated [`PANDA_FLANGE_OFFSET`] along its z axis.
    Flange,
    /// Tool frame: flange composed with [`Panda::tool`].
    Tool,
}

/// A Panda arm placed in the world, with its tool and limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Panda {
    /// Pose of the arm base in the world (`wTb`).
    pub base: Isometry3<f64>,
    /// Pose of the tool in the flange frame (`fTt`).
    pub tool: Isometry3<f64>,
    /// Lower joint limits (rad).
    pub q_min: SVector<f64, 7>,
    /// Upper joint limits (rad).
    pub q_max: SVector<f64, 7>,
    /// Joint speed limits, absolute value (rad/s).
    pub qdot_max: SVector<f64, 7>,
}

impl Default for Panda {
    /// Base at the world origin, Franka Hand TCP tool (0.1034 m along flange z, rotated
    /// -pi/4 about z), limits of docs/MATH.md, section Robots.
    fn default() -> Self {
        Self {
            base: Isometry3::identity(),
            tool: franka_hand_tcp(),
            q_min: SVector::from(PANDA_Q_MIN),
            q_max: SVector::from(PANDA_Q_MAX),
            qdot_max: SVector::from(PANDA_QDOT_MAX),
        }
    }
}

/// The Franka Hand TCP in the flange frame: translation 0.1034 m along z, rotation -pi/4
/// about z (`fTt`).
pub fn franka_hand_tcp() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, PANDA_HAND_TCP_OFFSET),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_4),
    )
}

/// All DH frames of one configuration, in base axes.
struct Chain {
    /// Joint axes `z_i` (z of DH frame `i`), `i = 1..=7` stored at `i - 1`.
    axes: [Vector3<f64>; 7],
    /// Origins `o_i` of DH frame `i`.
    origins: [Vector3<f64>; 7],
    /// Rotation of DH frame 7.
    r7: Matrix3<f64>,
}

/// One pass over the 7 joints (no allocation): `visit(i, x, y, z, o)` gets the axes and
/// origin of DH frame `i + 1` in base axes.
#[inline]
fn walk(
    q: &SVector<f64, 7>,
    mut visit: impl FnMut(usize, &Vector3<f64>, &Vector3<f64>, &Vector3<f64>, &Vector3<f64>),
) {
    let mut x = Vector3::x();
    let mut y = Vector3::y();
    let mut z = Vector3::z();
    let mut o = Vector3::zeros();
    for (i, dh) in PANDA_DH.iter().enumerate() {
        // R_{i-1} Rx(alpha): x unchanged.
        let my = y * dh.cos_alpha + z * dh.sin_alpha;
        let mz = z * dh.cos_alpha - y * dh.sin_alpha;
        // Tx(a) along x_{i-1}, then Tz(d) along z_i.
        o += x * dh.a + mz * dh.d;
        // ... Rz(q_i).
        let (s, c) = q[i].sin_cos();
        let nx = x * c + my * s;
        y = my * c - x * s;
        x = nx;
        z = mz;
        visit(i, &x, &y, &z, &o);
    }
}

/// All DH frames of one configuration, in base axes.
#[inline]
fn chain(q: &SVector<f64, 7>) -> Chain {
    let mut axes = [Vector3::zeros(); 7];
    let mut origins = [Vector3::zeros(); 7];
    let mut r7 = Matrix3::identity();
    walk(q, |i, x, y, z, o| {
        axes[i] = *z;
        origins[i] = *o;
        if i == 6 {
            r7 = Matrix3::from_columns(&[*x, *y, *z]);
        }
    });
    Chain { axes, origins, r7 }
}

/// Rotation matrix and origin of `frame` in base axes, from a computed chain.
#[inline]
fn frame_from_chain(panda: &Panda, ch: &Chain, frame: PandaFrame) -> (Matrix3<f64>, Vector3<f64>) {
    let o7 = ch.origins[6];
    let z7 = ch.axes[6];
    match frame {
        PandaFrame::Link7 => (ch.r7, o7),
        PandaFrame::Flange => (ch.r7, o7 + z7 * PANDA_FLANGE_OFFSET),
        PandaFrame::Tool => {
            let pf = o7 + z7 * PANDA_FLANGE_OFFSET;
            let rt = panda.tool.rotation.to_rotation_matrix();
            (
                ch.r7 * rt.matrix(),
                pf + ch.r7 * panda.tool.translation.vector,
            )
        }
    }
}

/// Isometry from a (orthonormal) rotation matrix and a translation.
#[inline]
pub(crate) fn isometry_from(r: &Matrix3<f64>, p: &Vector3<f64>) -> Isometry3<f64> {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
    Isometry3::from_parts(
        Translation3::from(*p),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

impl Panda {
    /// This arm with its base pose in the world set to `base` (`wTb`).
    pub fn with_base(mut self, base: Isometry3<f64>) -> Self {
        self.base = base;
        self
    }

    /// This arm with its tool pose in the flange frame set to `tool` (`fTt`).
    pub fn with_tool(mut self, tool: Isometry3<f64>) -> Self {
        self.tool = tool;
        self
    }

    /// Pose of `frame` in the arm base frame (`bTframe`) at joint angles `q`.
    pub fn pose_in_base(&self, q: &SVector<f64, 7>, frame: PandaFrame) -> Isometry3<f64> {
        let ch = chain(q);
        let (r, p) = frame_from_chain(self, &ch, frame);
        isometry_from(&r, &p)
    }

    /// Poses of DH frames 1 to 7 in the arm base frame at joint angles `q`. DH frame `i`
    /// is URDF `panda_link{i}` of franka_description (the base is `panda_link0`).
    pub fn links_in_base(&self, q: &SVector<f64, 7>) -> [Isometry3<f64>; 7] {
        let mut links = [Isometry3::identity(); 7];
        walk(q, |i, x, y, z, o| {
            links[i] = isometry_from(&Matrix3::from_columns(&[*x, *y, *z]), o);
        });
        links
    }

    /// Pose (`bTframe`) and geometric Jacobian of `frame` in base axes: rows `[w; v]`
    /// (angular velocity; linear velocity of the frame origin), columns the joint rates.
    /// Column `i` is `[z_i; z_i x (p - o_i)]` with `z_i`, `o_i` the axis and origin of DH
    /// frame `i`.
    pub fn jacobian_in_base(
        &self,
        q: &SVector<f64, 7>,
        frame: PandaFrame,
    ) -> (Isometry3<f64>, Jacobian<7>) {
        let ch = chain(q);
        let (r, p) = frame_from_chain(self, &ch, frame);
        let mut j = Jacobian::<7>::zeros();
        for (i, (z, o)) in ch.axes.iter().zip(ch.origins.iter()).enumerate() {
            let v = z.cross(&(p - o));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(z);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&v);
        }
        (isometry_from(&r, &p), j)
    }

    /// Pose of `frame` in the world (`wTframe = base * bTframe`).
    pub fn pose(&self, q: &SVector<f64, 7>, frame: PandaFrame) -> Isometry3<f64> {
        self.base * self.pose_in_base(q, frame)
    }

    /// World pose (`wTframe`) and geometric Jacobian of `frame` in world axes: rows
    /// `[w; v]`, columns the joint rates (base Jacobian with both row blocks rotated by the
    /// base rotation).
    pub fn jacobian(
        &self,
        q: &SVector<f64, 7>,
        frame: PandaFrame,
    ) -> (Isometry3<f64>, Jacobian<7>) {
        let (pose_b, jb) = self.jacobian_in_base(q, frame);
        let rb = self.base.rotation.to_rotation_matrix();
        let rb = rb.matrix();
        let mut j = Jacobian::<7>::zeros();
        j.fixed_view_mut::<3, 7>(0, 0)
            .copy_from(&(rb * jb.fixed_view::<3, 7>(0, 0)));
        j.fixed_view_mut::<3, 7>(3, 0)
            .copy_from(&(rb * jb.fixed_view::<3, 7>(3, 0)));
        (self.base * pose_b, j)
    }

    /// `true` when every joint of `q` is within `[q_min, q_max]`.
    pub fn within_limits(&self, q: &SVector<f64, 7>) -> bool {
        q.iter()
            .zip(self.q_min.iter().zip(self.q_max.iter()))
            .all(|(qi, (lo, hi))| qi >= lo && qi <= hi)
    }
}
