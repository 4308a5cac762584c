//! Cooperative manipulation coordinator.
//!
//! Every arm holding a common object runs its own task-priority solve and reports what it
//! would do on its own. The coordinator fuses those reports into one object twist that
//! every arm can actually produce, so that the arms stop fighting each other through the
//! object:
//!
//! 1. weights `mu_i = mu0 + ||xref_i - xdot_i||` ([`weight`]): an arm held back from its
//!    reference by its own safety tasks gets the larger say;
//! 2. weighted mean `xhat = sum_i mu_i xdot_i / sum_i mu_i`;
//! 3. feasible cooperative velocity: `xhat` stacked once per arm is projected onto the null
//!    space of the constraint "all arms produce the same object twist" and then onto each
//!    arm's producible twists ([`cooperate_pair`], [`cooperate`]);
//! 4. optionally, a grasp-stress correction pulling the object poses the arms imply back
//!    onto their mean ([`stress_correction`], [`mean_pose`]).
//!
//! Twists are 6-vectors `[w; v]` (angular first) in the world frame.
//!
//! Both paths use fixed-size matrices only and never touch the heap: the two-arm one
//! ([`cooperate_pair`]) an SVD of the 6 x 12 constraint, the `N > 2` one of [`cooperate`]
//! a 6 x 6 system ([`common`]), linear in `N`.

pub mod collect;
pub mod common;
pub mod node;
pub mod process;

pub use node::{CoordinatorError, CoordinatorNode};

use tandem_messages::MAX_ROBOTS;
pub use tandem_missions::tasks::{object_projector, PROJECTOR_EPS};
use tandem_missions::Coordination;

use nalgebra::{Isometry3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3, SVD};

/// An object twist `[w; v]` (angular first), world frame.
pub type Twist = SVector<f64, 6>;

/// Singular values of the constraint matrix `C` at or below this are treated as zero when
/// forming its null-space projector.
///
/// Absolute: when every `H_i` is an orthogonal projector, the singular values of `C` lie in
/// `[0, 2]`, so no scaling is needed.
pub const NULLSPACE_EPS: f64 = 1e-9;

/// What one arm reports to the coordinator each cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmRequest {
    /// Object twist the arm would produce on its own: `J_o,i qdot_nc,i`.
    pub xdot_nc: Twist,
    /// Object twist the arm was asked to produce.
    pub xref: Twist,
    /// `H_i = J_o,i pinv(J_o,i)`: projector onto the object twists the arm can produce
    /// (see [`object_projector`]).
    pub h: SMatrix<f64, 6, 6>,
    /// Object pose the arm implies: its tool pose times its stored tool-to-object transform.
    pub implied_object: Isometry3<f64>,
}

/// Tuning of the coordinator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoordinatorParams {
    /// Floor of every weight; keeps `sum_i mu_i > 0` when all arms are on their reference.
    pub mu0: f64,
    /// Grasp-stress feedback gain `k_s >= 0` (1/s); `0` disables the feedback.
    pub stress_gain: f64,
}

/// The mission's defaults ([`Coordination::default`]): stated once, in missions.
impl Default for CoordinatorParams {
    fn default() -> Self {
        let d = Coordination::default();
        Self {
            mu0: d.mu0,
            stress_gain: d.stress_gain,
        }
    }
}

/// Result of coordinating two arms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cooperation {
    /// `mu_a`, `mu_b` (see [`weight`]).
    pub weights: [f64; 2],
    /// Weighted mean of the non-cooperative object twists.
    pub xhat: Twist,
    /// Cooperative object twist each arm must track, stress correction included.
    pub xtilde: [Twist; 2],
}

/// Weight `mu_i = mu0 + ||xref_i - xdot_nc_i||` of one arm.
pub fn weight(mu0: f64, req: &ArmRequest) -> f64 {
    mu0 + (req.xref - req.xdot_nc).norm()
}

/// Rotation vector `rho` (world frame) with `to = exp([rho x]) from`, i.e. `log(to from^T)`,
/// of angle at most `pi`.
pub fn versor(from: &UnitQuaternion<f64>, to: &UnitQuaternion<f64>) -> Vector3<f64> {
    // Quaternions rather than rotation matrices: the log stays well conditioned near pi and
    // `scaled_axis` already picks the shorter of the two quaternion signs.
    (to * from.inverse()).scaled_axis()
}

/// Mean of poses: average position; rotation `exp(mean_i log(R_i R_0^T)) R_0`.
///
/// Averaging rotation vectors about the first pose is accurate while the poses are close,
/// which is the case it exists for (poses implied by arms holding one object).
///
/// # Panics
/// If `poses` is empty.
pub fn mean_pose(poses: &[Isometry3<f64>]) -> Isometry3<f64> {
    assert!(!poses.is_empty(), "mean_pose of no poses");
    mean_pose_iter(poses.iter())
}

fn mean_pose_iter<'a, I>(poses: I) -> Isometry3<f64>
where
    I: Iterator<Item = &'a Isometry3<f64>> + Clone,
{
    let mut it = poses.clone();
    let r0 = it.next().expect("at least one pose").rotation;
    let mut n = 0.0;
    let mut t = Vector3::zeros();
    let mut rho = Vector3::zeros();
    for p in poses {
        n += 1.0;
        t += p.translation.vector;
        rho += versor(&r0, &p.rotation);
    }
    Isometry3::from_parts(
        Translation3::from(t / n),
        UnitQuaternion::from_scaled_axis(rho / n) * r0,
    )
}

/// Grasp-stress correction `gain [versor(implied -> mean); mean.t - implied.t]` of one arm.
pub fn stress_correction(gain: f64, implied: &Isometry3<f64>, mean: &Isometry3<f64>) -> Twist {
    let w = versor(&implied.rotation, &mean.rotation);
    let v = mean.translation.vector - implied.translation.vector;
    gain * Twist::new(w.x, w.y, w.z, v.x, v.y, v.z)
}

/// Weighted mean `xhat` of two arms' non-cooperative twists, and their weights.
fn fuse_pair(mu0: f64, a: &ArmRequest, b: &ArmRequest) -> ([f64; 2], Twist) {
    let (mu_a, mu_b) = (weight(mu0, a), weight(mu0, b));
    let total = mu_a + mu_b;
    let xhat = if total > 0.0 {
        (a.xdot_nc * mu_a + b.xdot_nc * mu_b) / total
    } else {
        // Only reachable with mu0 <= 0 and both arms exactly on their reference: no arm has a
        // claim, so both count the same rather than dividing by zero.
        (a.xdot_nc + b.xdot_nc) * 0.5
    };
    ([mu_a, mu_b], xhat)
}

/// Feasible cooperative twists `blkdiag(H_a, H_b) (I - pinv(C) C) [xhat; xhat]` with
/// `C = [H_a  -H_b]`, without the stress correction.
///
/// Fixed size and allocation-free. The result satisfies `H_a x_a = x_a`, `H_b x_b = x_b` and
/// `x_a = x_b` (up to rounding) when `h_a`, `h_b` are orthogonal projectors.
pub fn feasible_pair(
    h_a: &SMatrix<f64, 6, 6>,
    h_b: &SMatrix<f64, 6, 6>,
    xhat: &Twist,
) -> [Twist; 2] {
    let mut c = SMatrix::<f64, 6, 12>::zeros();
    c.fixed_view_mut::<6, 6>(0, 0).copy_from(h_a);
    c.fixed_view_mut::<6, 6>(0, 6).copy_from(&(-h_b));
    let mut z = SVector::<f64, 12>::zeros();
    z.fixed_rows_mut::<6>(0).copy_from(xhat);
    z.fixed_rows_mut::<6>(6).copy_from(xhat);
    // (I - pinv(C) C) z = z - V_r V_r^T z, V_r the right singular vectors with s > eps: this
    // never forms pinv(C), and only needs V (a thin 6 x 12 V^T).
    let svd = SVD::new_unordered(c, false, true);
    let v_t = svd.v_t.expect("V^T was requested");
    let coeffs: SVector<f64, 6> = v_t * z;
    for (i, &s) in svd.singular_values.iter().enumerate() {
        if s > NULLSPACE_EPS {
            z.axpy(-coeffs[i], &v_t.row(i).transpose(), 1.0);
        }
    }
    [h_a * z.fixed_rows::<6>(0), h_b * z.fixed_rows::<6>(6)]
}

/// Coordinates two arms: weights, weighted mean `xhat`, and each arm's cooperative twist.
///
/// Fixed size and allocation-free.
pub fn cooperate_pair(params: &CoordinatorParams, a: &ArmRequest, b: &ArmRequest) -> Cooperation {
    let (weights, xhat) = fuse_pair(params.mu0, a, b);
    let mut xtilde = feasible_pair(&a.h, &b.h, &xhat);
    if params.stress_gain > 0.0 {
        let mean = mean_pose(&[a.implied_object, b.implied_object]);
        xtilde[0] += stress_correction(params.stress_gain, &a.implied_object, &mean);
        xtilde[1] += stress_correction(params.stress_gain, &b.implied_object, &mean);
    }
    Cooperation {
        weights,
        xhat,
        xtilde,
    }
}

/// Coordinates `N >= 2` arms: writes each arm's weight and cooperative twist, returns `xhat`.
///
/// For `N == 2` this is [`cooperate_pair`] (same numbers). For `N > 2` the feasible twist
/// is [`common::common_twist`]: the same projection onto the null space of the constraint
/// `C` (block row `k` = `[0 .. H_k  -H_{k+1} .. 0]`), solved as a 6 x 6 system. No
/// allocation either way.
///
/// # Panics
/// If fewer than two arms are given, or `weights_out` / `xtilde_out` are not `arms.len()` long.
pub fn cooperate(
    params: &CoordinatorParams,
    arms: &[ArmRequest],
    weights_out: &mut [f64],
    xtilde_out: &mut [Twist],
) -> Twist {
    let n = arms.len();
    assert!(n >= 2, "cooperation needs at least two arms, got {n}");
    assert_eq!(weights_out.len(), n, "weights_out length");
    assert_eq!(xtilde_out.len(), n, "xtilde_out length");

    if n == 2 {
        let coop = cooperate_pair(params, &arms[0], &arms[1]);
        weights_out.copy_from_slice(&coop.weights);
        xtilde_out.copy_from_slice(&coop.xtilde);
        return coop.xhat;
    }

    let mut total = 0.0;
    let mut sum = Twist::zeros();
    for (arm, mu) in arms.iter().zip(weights_out.iter_mut()) {
        *mu = weight(params.mu0, arm);
        total += *mu;
        sum += arm.xdot_nc * *mu;
    }
    let xhat = if total > 0.0 {
        sum / total
    } else {
        // See fuse_pair: nobody has a claim, so everybody counts the same.
        arms.iter().fold(Twist::zeros(), |acc, a| acc + a.xdot_nc) / n as f64
    };

    let y = common::common_twist(arms, &xhat);
    xtilde_out.fill(y);

    if params.stress_gain > 0.0 {
        let mean = mean_pose_iter(arms.iter().map(|a| &a.implied_object));
        for (arm, out) in arms.iter().zip(xtilde_out.iter_mut()) {
            *out += stress_correction(params.stress_gain, &arm.implied_object, &mean);
        }
    }
    xhat
}

/// The coordinator's step over messages: the requests of one tick in, the cooperative
/// velocities out.
#[derive(Clone, Debug)]
pub struct Coordinator {
    params: CoordinatorParams,
    /// Robots expected to send a request in a cooperative tick.
    robots: Vec<usize>,
}

fn arm_request(r: &tandem_messages::CoopRequest) -> ArmRequest {
    let [x, y, z, w] = r.object_orientation;
    ArmRequest {
        xdot_nc: Twist::from(r.xdot_nc),
        xref: Twist::from(r.xref),
        h: SMatrix::<f64, 6, 6>::from_fn(|i, j| r.h[i][j]),
        implied_object: Isometry3::from_parts(
            Translation3::from(Vector3::from(r.object_position)),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
        ),
    }
}

impl Coordinator {
    /// A coordinator of `robots` (mission indices of the arms that grasp the object).
    pub fn new(params: CoordinatorParams, robots: Vec<usize>) -> Self {
        Self { params, robots }
    }

    /// The coordinator of a mission: every robot takes part.
    pub fn for_mission(mission: &tandem_missions::Mission) -> Self {
        let params = CoordinatorParams {
            mu0: mission.coordination.mu0,
            stress_gain: mission.coordination.stress_gain,
        };
        Self::new(params, (0..mission.robots.len()).collect())
    }

    /// Cooperative velocities for `tick` from `requests` (any order). When an expected
    /// request is missing (or from another tick) the answer is not valid: every arm then
    /// holds the object still. No allocation.
    pub fn step(
        &self,
        tick: u64,
        requests: &[tandem_messages::CoopRequest],
    ) -> tandem_messages::CoopVelocity {
        let mut out = tandem_messages::CoopVelocity::default();
        out.header.tick = tick;
        let find = |robot: usize| {
            requests
                .iter()
                .find(|r| r.robot as usize == robot && r.header.tick == tick)
        };
        if self.robots.len() == 2 {
            let (Some(a), Some(b)) = (find(self.robots[0]), find(self.robots[1])) else {
                return out;
            };
            let coop = cooperate_pair(&self.params, &arm_request(a), &arm_request(b));
            for (k, &robot) in self.robots.iter().enumerate() {
                out.xtilde[robot] = coop.xtilde[k].into();
                out.weights[robot] = coop.weights[k];
            }
            out.xhat = coop.xhat.into();
        } else {
            let n = self.robots.len();
            let Some(first) = find(self.robots[0]) else {
                return out;
            };
            let mut arms = [arm_request(first); MAX_ROBOTS];
            for (slot, &r) in arms.iter_mut().zip(&self.robots) {
                let Some(req) = find(r) else { return out };
                *slot = arm_request(req);
            }
            let mut weights = [0.0; MAX_ROBOTS];
            let mut xtilde = [Twist::zeros(); MAX_ROBOTS];
            let xhat = cooperate(
                &self.params,
                &arms[..n],
                &mut weights[..n],
                &mut xtilde[..n],
            );
            out.xhat = xhat.into();
            for (k, &robot) in self.robots.iter().enumerate() {
                out.xtilde[robot] = xtilde[k].into();
                out.weights[robot] = weights[k];
            }
        }
        out.valid = 1;
        out
    }
}
