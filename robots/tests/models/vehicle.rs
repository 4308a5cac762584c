//! Vehicle pose, rpy rates and explicit-Euler integration.

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use tandem_robots::frames::{exp_rotation, rpy_rotation, versor_lemma};
use tandem_robots::uvms::{integrate_vehicle, rpy_rates, VehiclePose};

/// The standard ZYX map `w_body = E(rpy) rpy_dot`.
fn e_map(rpy: &Vector3<f64>) -> Matrix3<f64> {
    let (sr, cr) = rpy.x.sin_cos();
    let (sp, cp) = rpy.y.sin_cos();
    Matrix3::new(1.0, 0.0, -sp, 0.0, cr, sr * cp, 0.0, -sr, cr * cp)
}

#[test]
fn rpy_rates_inverts_standard_e_map() {
    let mut rng = StdRng::seed_from_u64(3);
    for _ in 0..50 {
        let rpy = Vector3::new(
            rng.random_range(-3.1..3.1),
            rng.random_range(-1.4..1.4),
            rng.random_range(-3.1..3.1),
        );
        let rates = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let w = e_map(&rpy) * rates;
        let back = rpy_rates(&rpy, &w);
        assert!((back - rates).amax() < 1e-12, "{back} vs {rates}");
        // And E really is the body-frame map: R(rpy + rates h) ~ R(rpy) exp([w] h).
        let h = 1e-6;
        let r0 = rpy_rotation(&rpy);
        let r1 = rpy_rotation(&(rpy + rates * h));
        let w_fd = versor_lemma(&r0, &r1) / h; // world axes
        let w_world = r0 * w;
        assert!((w_fd - w_world).amax() < 1e-5, "{w_fd} vs {w_world}");
    }
}

/// Integrate constant body rates from `start` for `t` seconds in steps of `dt`.
fn integrate(
    start: &VehiclePose,
    v: &Vector3<f64>,
    w: &Vector3<f64>,
    t: f64,
    dt: f64,
) -> VehiclePose {
    let steps = (t / dt).round() as usize;
    let mut pose = *start;
    for _ in 0..steps {
        pose = integrate_vehicle(&pose, v, w, dt);
    }
    pose
}

fn rotation_error(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    versor_lemma(a, b).norm()
}

#[test]
fn constant_body_rate_matches_exact_rotation_to_first_order() {
    let start = VehiclePose::from_eta([1.0, -2.0, -5.0, 0.2, -0.3, 0.8]);
    let t = 1.0;
    let v = Vector3::new(0.4, -0.1, 0.2);
    for w in [
        Vector3::new(0.5, 0.0, 0.0),
        Vector3::new(0.0, 0.5, 0.0),
        Vector3::new(0.0, 0.0, 0.5),
    ] {
        let r0 = rpy_rotation(&start.rpy);
        let exact = r0 * exp_rotation(&(w * t));
        // Constant body v and w about a body axis: closed-form position
        // p(t) = p0 + R0 * int_0^t exp([w] s) ds * v.
        let n = 2000;
        let mut integral = Vector3::zeros();
        for k in 0..n {
            let s = (k as f64 + 0.5) * t / n as f64;
            integral += exp_rotation(&(w * s)) * v * (t / n as f64);
        }
        let p_exact = start.position + r0 * integral;

        let coarse = integrate(&start, &v, &w, t, 1e-2);
        let fine = integrate(&start, &v, &w, t, 1e-3);
        let e_coarse = rotation_error(&rpy_rotation(&coarse.rpy), &exact);
        let e_fine = rotation_error(&rpy_rotation(&fine.rpy), &exact);
        let ep_coarse = (coarse.position - p_exact).norm();
        let ep_fine = (fine.position - p_exact).norm();
        println!("w {w:?}: rot err dt=1e-2 {e_coarse:.2e}, 1e-3 {e_fine:.2e}; pos {ep_coarse:.2e}, {ep_fine:.2e}");
        // O(dt): small, and ~10x smaller for a 10x smaller step.
        assert!(e_fine < 1e-2 && ep_fine < 1e-2);
        assert!(e_fine < e_coarse / 5.0 || e_fine < 1e-9, "not first order");
        assert!(
            ep_fine < ep_coarse / 5.0 || ep_fine < 1e-9,
            "not first order"
        );
        // One step is exactly the formula of docs/MATH.md.
        let one = integrate_vehicle(&start, &v, &w, 0.01);
        let expect_p = start.position + rpy_rotation(&start.rpy) * v * 0.01;
        let expect_rpy = start.rpy + rpy_rates(&start.rpy, &w) * 0.01;
        assert!((one.position - expect_p).amax() < 1e-15);
        assert!((one.rpy - expect_rpy).amax() < 1e-15);
    }
}

#[test]
fn vehicle_pose_isometry_and_eta() {
    let eta = [1.0, 2.0, -3.0, 0.3, -0.4, 2.0];
    let pose = VehiclePose::from_eta(eta);
    assert_eq!(pose.eta(), eta);
    let iso = pose.isometry();
    let r = rpy_rotation(&pose.rpy);
    assert!((iso.rotation.to_rotation_matrix().matrix() - r.matrix()).amax() < 1e-14);
    assert!((pose.rotation_matrix() - r.matrix()).amax() < 1e-15);
    assert_eq!(iso.translation.vector, Vector3::new(1.0, 2.0, -3.0));
}
