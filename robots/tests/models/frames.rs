//! Rotation helpers, versor lemmas, errors and saturation.

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;
use tandem_robots::frames::*;

fn random_unit(rng: &mut StdRng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n = v.norm();
        if n > 0.1 && n < 1.0 {
            return v / n;
        }
    }
}

fn random_rotation(rng: &mut StdRng) -> Rotation3<f64> {
    let axis = random_unit(rng);
    Rotation3::new(axis * rng.random_range(0.0..PI))
}

#[test]
fn skew_is_cross_product() {
    let a = Vector3::new(0.3, -1.2, 2.0);
    let b = Vector3::new(-0.7, 0.4, 1.1);
    assert!((skew(&a) * b - a.cross(&b)).amax() < 1e-15);
    assert!((skew(&a) + skew(&a).transpose()).amax() == 0.0);
}

#[test]
fn elementary_and_rpy_rotations() {
    let (r, p, y) = (0.3, -0.5, 2.2);
    let expected = rot_z(y) * rot_y(p) * rot_x(r);
    let got = rpy_rotation(&Vector3::new(r, p, y));
    assert!((got.matrix() - expected.matrix()).amax() < 1e-15);
    let na = Rotation3::from_euler_angles(r, p, y);
    assert!((got.matrix() - na.matrix()).amax() < 1e-15);
    assert!(
        (rot_x(0.4).matrix() - Rotation3::from_axis_angle(&Vector3::x_axis(), 0.4).matrix()).amax()
            < 1e-15
    );
    assert!(
        (rot_y(0.4).matrix() - Rotation3::from_axis_angle(&Vector3::y_axis(), 0.4).matrix()).amax()
            < 1e-15
    );
    assert!(
        (rot_z(0.4).matrix() - Rotation3::from_axis_angle(&Vector3::z_axis(), 0.4).matrix()).amax()
            < 1e-15
    );
}

#[test]
fn rpy_round_trip() {
    let mut rng = StdRng::seed_from_u64(5);
    for _ in 0..200 {
        let rpy = Vector3::new(
            rng.random_range(-3.1..3.1),
            rng.random_range(-1.5..1.5),
            rng.random_range(-3.1..3.1),
        );
        let back = rotation_rpy(&rpy_rotation(&rpy));
        assert!((back - rpy).amax() < 1e-9, "{rpy} -> {back}");
    }
    // Gimbal lock: the angles differ but the rotation is reproduced.
    let rpy = Vector3::new(0.4, PI / 2.0, 1.0);
    let r = rpy_rotation(&rpy);
    let back = rpy_rotation(&rotation_rpy(&r));
    assert!((back.matrix() - r.matrix()).amax() < 1e-9);
}

#[test]
fn versor_lemma_round_trip_random_and_near_pi() {
    let mut rng = StdRng::seed_from_u64(17);
    let mut cases = Vec::new();
    for _ in 0..200 {
        let from = random_rotation(&mut rng);
        let to = random_rotation(&mut rng);
        cases.push((from, to));
    }
    for angle in [3.1, PI - 1e-6, PI - 1e-9, PI, 1e-9, 0.0] {
        for _ in 0..20 {
            let from = random_rotation(&mut rng);
            let rho = random_unit(&mut rng) * angle;
            cases.push((from, Rotation3::new(rho) * from));
        }
    }
    let mut worst: f64 = 0.0;
    for (from, to) in &cases {
        let rho = versor_lemma(from, to);
        assert!(rho.norm() <= PI + 1e-12);
        let back = exp_rotation(&rho) * from;
        let e = (back.matrix() - to.matrix()).amax();
        worst = worst.max(e);
        assert!(e < 1e-9, "round trip error {e:e} for angle {}", rho.norm());
    }
    // The angle is recovered near pi too.
    let from = Rotation3::new(Vector3::new(0.2, -0.3, 0.1));
    let rho_true = Vector3::new(1.0, 2.0, -0.5).normalize() * 3.1;
    let rho = versor_lemma(&from, &(Rotation3::new(rho_true) * from));
    assert!((rho - rho_true).amax() < 1e-12, "{rho} vs {rho_true}");
    println!("versor lemma round trip max error {worst:.2e}");
}

#[test]
fn reduced_versor_lemma_rotates_a_onto_b() {
    let mut rng = StdRng::seed_from_u64(19);
    for _ in 0..200 {
        let a = random_unit(&mut rng);
        let b = random_unit(&mut rng);
        let rho = reduced_versor_lemma(&a, &b);
        assert!(rho.dot(&a).abs() < 1e-12 && rho.dot(&b).abs() < 1e-12);
        let rotated = Rotation3::new(rho) * a;
        assert!((rotated - b).amax() < 1e-12);
    }
    let a = Vector3::new(0.0, 0.6, 0.8);
    assert_eq!(reduced_versor_lemma(&a, &a), Vector3::zeros());
    let flip = reduced_versor_lemma(&a, &(-a));
    assert!((flip.norm() - PI).abs() < 1e-12 && flip.dot(&a).abs() < 1e-12);
    assert!((Rotation3::new(flip) * a + a).amax() < 1e-12);
    let r = reduced_versor_lemma(&Vector3::x(), &Vector3::y());
    assert!((r - Vector3::new(0.0, 0.0, PI / 2.0)).amax() < 1e-15);
}

#[test]
fn cartesian_error_is_world_frame() {
    let current = Isometry3::from_parts(
        Translation3::new(0.1, 0.2, 0.3),
        UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
    );
    let goal = Isometry3::from_parts(
        Translation3::new(-0.4, 0.5, 1.0),
        UnitQuaternion::from_euler_angles(-1.0, 0.7, 2.9),
    );
    let (ang, lin) = cartesian_error(&current, &goal);
    let vl = versor_lemma(
        &current.rotation.to_rotation_matrix(),
        &goal.rotation.to_rotation_matrix(),
    );
    assert!((ang - vl).amax() < 1e-12);
    assert!((lin - Vector3::new(-0.5, 0.3, 0.7)).amax() < 1e-15);
    let moved = UnitQuaternion::from_scaled_axis(ang) * current.rotation;
    assert!(moved.angle_to(&goal.rotation) < 1e-12);
}

#[test]
fn saturate_caps_the_norm() {
    let v = Vector3::new(3.0, 4.0, 0.0);
    assert_eq!(saturate(&v, 10.0), v);
    assert!((saturate(&v, 1.0) - Vector3::new(0.6, 0.8, 0.0)).amax() < 1e-15);
    assert_eq!(saturate(&Vector3::zeros(), 0.0), Vector3::zeros());
    assert!(saturate(&v, 0.0).norm() == 0.0);
}

#[test]
fn log_rotation_inverts_exp() {
    let rho = Vector3::new(0.4, -2.0, 1.5);
    assert!((log_rotation(&exp_rotation(&rho)) - rho).amax() < 1e-12);
}
