//! Geometric Jacobians against central finite differences of the forward kinematics.

use nalgebra::{Isometry3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use tandem_robots::frames::{exp_rotation, rotation_rpy, rpy_rotation, versor_lemma};
use tandem_robots::panda::{Panda, PandaFrame};
use tandem_robots::robust::RobustArm;
use tandem_robots::uvms::{Uvms, VehiclePose};

const H: f64 = 1e-6;
const TOL: f64 = 1e-6;
const CONFIGS: usize = 20;

/// `[w; v]` twist that moves `minus` to `plus` over `2h` (world axes).
fn fd_twist(minus: &Isometry3<f64>, plus: &Isometry3<f64>, h: f64) -> SVector<f64, 6> {
    let w = versor_lemma(
        &minus.rotation.to_rotation_matrix(),
        &plus.rotation.to_rotation_matrix(),
    ) / (2.0 * h);
    let v = (plus.translation.vector - minus.translation.vector) / (2.0 * h);
    SVector::<f64, 6>::new(w.x, w.y, w.z, v.x, v.y, v.z)
}

fn random_q(rng: &mut StdRng, lo: &SVector<f64, 7>, hi: &SVector<f64, 7>) -> SVector<f64, 7> {
    SVector::<f64, 7>::from_fn(|i, _| rng.random_range(lo[i]..hi[i]))
}

/// FD Jacobian over the joints of `fk`.
fn fd_joint_jacobian(
    fk: impl Fn(&SVector<f64, 7>) -> Isometry3<f64>,
    q: &SVector<f64, 7>,
) -> SMatrix<f64, 6, 7> {
    let mut j = SMatrix::<f64, 6, 7>::zeros();
    for c in 0..7 {
        let mut qp = *q;
        let mut qm = *q;
        qp[c] += H;
        qm[c] -= H;
        j.set_column(c, &fd_twist(&fk(&qm), &fk(&qp), H));
    }
    j
}

fn check<const N: usize>(
    name: &str,
    analytic: &SMatrix<f64, 6, N>,
    numeric: &SMatrix<f64, 6, N>,
) -> f64 {
    let e = (analytic - numeric).amax();
    assert!(
        e < TOL,
        "{name}: Jacobian vs finite differences max error {e:e}\nanalytic {analytic}\nnumeric {numeric}"
    );
    e
}

#[test]
fn panda_jacobians_match_finite_differences() {
    let mut rng = StdRng::seed_from_u64(7);
    let base = Isometry3::from_parts(
        Translation3::new(1.06, -0.01, 0.2),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 2.5),
    );
    let panda = Panda::default().with_base(base);
    let mut worst: f64 = 0.0;
    for _ in 0..CONFIGS {
        let q = random_q(&mut rng, &panda.q_min, &panda.q_max);
        for frame in [PandaFrame::Link7, PandaFrame::Flange, PandaFrame::Tool] {
            let (pose, j) = panda.jacobian(&q, frame);
            let pose_err = (pose.to_homogeneous() - panda.pose(&q, frame).to_homogeneous()).amax();
            assert!(pose_err < 1e-12, "{frame:?}: jacobian pose != pose");
            let num = fd_joint_jacobian(|q| panda.pose(q, frame), &q);
            worst = worst.max(check(&format!("panda world {frame:?}"), &j, &num));
            let (_, jb) = panda.jacobian_in_base(&q, frame);
            let num_b = fd_joint_jacobian(|q| panda.pose_in_base(q, frame), &q);
            worst = worst.max(check(&format!("panda base {frame:?}"), &jb, &num_b));
        }
    }
    println!("panda: max |J - J_fd| = {worst:.2e}");
}

#[test]
fn robust_jacobian_matches_finite_differences() {
    let mut rng = StdRng::seed_from_u64(11);
    let arm = RobustArm::default();
    let mut worst: f64 = 0.0;
    for _ in 0..CONFIGS {
        let q = random_q(&mut rng, &arm.q_min, &arm.q_max);
        let (pose, j) = arm.jacobian(&q);
        assert!((pose.to_homogeneous() - arm.pose(&q).to_homogeneous()).amax() < 1e-12);
        let num = fd_joint_jacobian(|q| arm.pose(q), &q);
        worst = worst.max(check("robust", &j, &num));
    }
    println!("robust: max |J - J_fd| = {worst:.2e}");
}

/// Vehicle moved by the body-frame motion `[v; w] * h`: position += R v h,
/// R <- R exp([w] h).
fn move_vehicle(pose: &VehiclePose, v: &Vector3<f64>, w: &Vector3<f64>, h: f64) -> VehiclePose {
    let r = rpy_rotation(&pose.rpy);
    let r_new = r * exp_rotation(&(w * h));
    VehiclePose {
        position: pose.position + r * v * h,
        rpy: rotation_rpy(&r_new),
    }
}

#[test]
fn uvms_tool_jacobian_matches_finite_differences() {
    let mut rng = StdRng::seed_from_u64(13);
    let uvms = Uvms::default();
    let mut worst: f64 = 0.0;
    for _ in 0..CONFIGS {
        let q = random_q(&mut rng, &uvms.arm.q_min, &uvms.arm.q_max);
        let vehicle = VehiclePose {
            position: Vector3::new(
                rng.random_range(-10.0..10.0),
                rng.random_range(-10.0..10.0),
                rng.random_range(-40.0..-1.0),
            ),
            rpy: Vector3::new(
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
                rng.random_range(-3.1..3.1),
            ),
        };
        let (pose, j) = uvms.tool_jacobian(&q, &vehicle);
        let pose_err =
            (pose.to_homogeneous() - uvms.tool_pose(&q, &vehicle).to_homogeneous()).amax();
        assert!(pose_err < 1e-12, "tool_jacobian pose != tool_pose");

        let mut num = SMatrix::<f64, 6, 13>::zeros();
        let arm_part = fd_joint_jacobian(|q| uvms.tool_pose(q, &vehicle), &q);
        num.fixed_view_mut::<6, 7>(0, 0).copy_from(&arm_part);
        for k in 0..6 {
            let mut v = Vector3::zeros();
            let mut w = Vector3::zeros();
            if k < 3 {
                v[k] = 1.0;
            } else {
                w[k - 3] = 1.0;
            }
            let plus = uvms.tool_pose(&q, &move_vehicle(&vehicle, &v, &w, H));
            let minus = uvms.tool_pose(&q, &move_vehicle(&vehicle, &v, &w, -H));
            num.set_column(7 + k, &fd_twist(&minus, &plus, H));
        }
        worst = worst.max(check("uvms", &j, &num));
    }
    println!("uvms: max |J - J_fd| = {worst:.2e}");
}

/// Sanity: the arm base of the UVMS sits where the mount puts it.
#[test]
fn uvms_arm_base_position() {
    let uvms = Uvms::default();
    let vehicle = VehiclePose::from_eta([1.0, 2.0, -3.0, 0.1, -0.2, 0.7]);
    let expected = vehicle.isometry() * nalgebra::Point3::new(0.85, 0.0, -0.42);
    assert!((uvms.arm_base_position(&vehicle) - expected.coords).amax() < 1e-12);
    assert!((uvms.arm_base_pose(&vehicle).translation.vector - expected.coords).amax() < 1e-12);
    // At q = 0 the tool is the arm base shifted by [-0.1455, 0, 1.2665] in base axes,
    // i.e. [0.1455, 0, 1.2665] in vehicle axes (mount Rz(pi)).
    let tool_v = uvms.tool_pose_in_vehicle(&SVector::zeros());
    let p = tool_v.translation.vector;
    assert!((p - Vector3::new(0.85 + 0.1455, 0.0, -0.42 + 1.2665)).amax() < 1e-12);
}
