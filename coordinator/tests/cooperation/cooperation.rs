//! Behaviour of the coordinator: weighting, feasibility, stress feedback, N arms.

use nalgebra::{Isometry3, SMatrix, Translation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use tandem_coordinator::{
    cooperate, cooperate_pair, mean_pose, object_projector, versor, weight, ArmRequest,
    CoordinatorParams, Twist,
};

type M6 = SMatrix<f64, 6, 6>;

fn arm(xdot_nc: Twist, xref: Twist, h: M6) -> ArmRequest {
    ArmRequest {
        xdot_nc,
        xref,
        h,
        implied_object: Isometry3::identity(),
    }
}

fn random_twist(rng: &mut StdRng) -> Twist {
    Twist::from_fn(|_, _| rng.random_range(-1.0..1.0))
}

/// `H = J pinv(J)` of a random 6 x 7 Jacobian whose last row is a combination of two others,
/// so that `H` has rank 5.
fn rank5_projector(rng: &mut StdRng) -> M6 {
    let mut j = SMatrix::<f64, 6, 7>::from_fn(|_, _| rng.random_range(-1.0..1.0));
    let (a, b) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
    let row = j.row(0) * a + j.row(1) * b;
    j.set_row(5, &row);
    let h = object_projector(&j);
    assert!((h.trace() - 5.0).abs() < 1e-9, "rank {}", h.trace());
    h
}

fn constraint_residual(h_a: &M6, h_b: &M6, xa: &Twist, xb: &Twist) -> f64 {
    (h_a * xa - h_b * xb).norm()
}

#[test]
fn projector_is_symmetric_idempotent() {
    let mut rng = StdRng::seed_from_u64(1);
    for _ in 0..20 {
        let h = rank5_projector(&mut rng);
        assert!((h - h.transpose()).norm() < 1e-12);
        assert!((h * h - h).norm() < 1e-12);
    }
    let full = SMatrix::<f64, 6, 7>::from_fn(|_, _| rng.random_range(-1.0..1.0));
    assert!((object_projector(&full) - M6::identity()).norm() < 1e-12);
}

#[test]
fn full_rank_arms_get_the_weighted_mean() {
    let mut rng = StdRng::seed_from_u64(2);
    let params = CoordinatorParams::default();
    for _ in 0..50 {
        let a = arm(
            random_twist(&mut rng),
            random_twist(&mut rng),
            M6::identity(),
        );
        let b = arm(
            random_twist(&mut rng),
            random_twist(&mut rng),
            M6::identity(),
        );
        let coop = cooperate_pair(&params, &a, &b);
        let (mu_a, mu_b) = (weight(params.mu0, &a), weight(params.mu0, &b));
        assert_eq!(coop.weights, [mu_a, mu_b]);
        let expected = (a.xdot_nc * mu_a + b.xdot_nc * mu_b) / (mu_a + mu_b);
        assert!((coop.xhat - expected).norm() < 1e-12);
        assert!((coop.xtilde[0] - coop.xhat).norm() < 1e-12);
        assert!((coop.xtilde[1] - coop.xhat).norm() < 1e-12);
    }
}

#[test]
fn held_back_arm_gets_the_larger_weight() {
    let params = CoordinatorParams::default();
    let xref = Twist::new(0.0, 0.0, 0.1, 0.2, 0.0, 0.0);
    // Arm a is held back by its safety tasks; arm b tracks its reference almost exactly.
    let a = arm(Twist::zeros(), xref, M6::identity());
    let b = arm(xref * 0.99, xref, M6::identity());
    let coop = cooperate_pair(&params, &a, &b);
    assert!(coop.weights[0] > coop.weights[1], "{:?}", coop.weights);
    assert!((coop.weights[0] - (1e-3 + xref.norm())).abs() < 1e-15);
    let to_a = (coop.xhat - a.xdot_nc).norm();
    let to_b = (coop.xhat - b.xdot_nc).norm();
    assert!(to_a < to_b, "xhat {to_a} from a, {to_b} from b");
}

#[test]
fn rank_deficient_arms_get_a_feasible_common_twist() {
    let mut rng = StdRng::seed_from_u64(3);
    let params = CoordinatorParams::default();
    for _ in 0..200 {
        let (h_a, h_b) = (rank5_projector(&mut rng), rank5_projector(&mut rng));
        let a = arm(random_twist(&mut rng), random_twist(&mut rng), h_a);
        let b = arm(random_twist(&mut rng), random_twist(&mut rng), h_b);
        let coop = cooperate_pair(&params, &a, &b);
        let [xa, xb] = coop.xtilde;
        assert!((h_a * xa - xa).norm() < 1e-9, "a infeasible");
        assert!((h_b * xb - xb).norm() < 1e-9, "b infeasible");
        assert!(constraint_residual(&h_a, &h_b, &xa, &xb) < 1e-9);
        assert!((xa - xb).norm() < 1e-9, "arms disagree");
        // Generic rank-5 H's share a 4-dimensional range, so something survives.
        assert!(xa.norm() > 1e-6 * coop.xhat.norm());
    }
}

#[test]
fn shared_deficiency_projects_xhat() {
    let mut rng = StdRng::seed_from_u64(4);
    let params = CoordinatorParams::default();
    for _ in 0..50 {
        let h = rank5_projector(&mut rng);
        let a = arm(random_twist(&mut rng), random_twist(&mut rng), h);
        let b = arm(random_twist(&mut rng), random_twist(&mut rng), h);
        let coop = cooperate_pair(&params, &a, &b);
        let expected = h * coop.xhat;
        assert!((coop.xtilde[0] - expected).norm() < 1e-9);
        assert!((coop.xtilde[1] - expected).norm() < 1e-9);
    }
}

#[test]
fn zero_in_zero_out() {
    let mut rng = StdRng::seed_from_u64(5);
    let params = CoordinatorParams {
        stress_gain: 2.0,
        ..CoordinatorParams::default()
    };
    let a = arm(Twist::zeros(), Twist::zeros(), rank5_projector(&mut rng));
    let b = arm(Twist::zeros(), Twist::zeros(), rank5_projector(&mut rng));
    let coop = cooperate_pair(&params, &a, &b);
    assert_eq!(coop.weights, [params.mu0, params.mu0]);
    assert_eq!(coop.xhat, Twist::zeros());
    assert!(coop.xtilde[0].norm() == 0.0 && coop.xtilde[1].norm() == 0.0);
}

#[test]
fn feasible_xhat_is_returned_unchanged() {
    let mut rng = StdRng::seed_from_u64(6);
    let params = CoordinatorParams::default();
    for _ in 0..50 {
        let (h_a, h_b) = (rank5_projector(&mut rng), rank5_projector(&mut rng));
        // A twist both arms can produce: first make one cooperative, then offer it as both
        // arms' own twist, so xhat is it.
        let seed = cooperate_pair(
            &params,
            &arm(random_twist(&mut rng), Twist::zeros(), h_a),
            &arm(random_twist(&mut rng), Twist::zeros(), h_b),
        );
        let x = seed.xtilde[0];
        let xref = random_twist(&mut rng);
        let coop = cooperate_pair(&params, &arm(x, xref, h_a), &arm(x, xref * 0.5, h_b));
        assert!((coop.xhat - x).norm() < 1e-12);
        assert!((coop.xtilde[0] - x).norm() < 1e-9);
        assert!((coop.xtilde[1] - x).norm() < 1e-9);
    }
}

fn pose(t: Vector3<f64>, rho: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_scaled_axis(rho))
}

#[test]
fn mean_pose_of_two() {
    let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
    let base = UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 1.2, -0.4));
    let p0 = Isometry3::from_parts(Translation3::new(1.0, 2.0, 3.0), base);
    let p1 = Isometry3::from_parts(
        Translation3::new(1.0, 2.2, 2.0),
        UnitQuaternion::from_scaled_axis(axis * 0.6) * base,
    );
    let m = mean_pose(&[p0, p1]);
    assert!((m.translation.vector - Vector3::new(1.0, 2.1, 2.5)).norm() < 1e-12);
    let expected = UnitQuaternion::from_scaled_axis(axis * 0.3) * base;
    assert!(m.rotation.angle_to(&expected) < 1e-12);
    assert!((versor(&p0.rotation, &m.rotation) - axis * 0.3).norm() < 1e-12);
    assert_eq!(mean_pose(&[p1]), p1);
}

#[test]
fn stress_feedback_pulls_implied_poses_together() {
    let mut rng = StdRng::seed_from_u64(7);
    for _ in 0..50 {
        let centre = random_twist(&mut rng);
        let offset_t = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)).normalize() * 5e-4;
        let offset_r = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)).normalize() * 5e-3;
        let c_t = centre.fixed_rows::<3>(3).into_owned();
        let c_r = centre.fixed_rows::<3>(0).into_owned();
        // 1 mm and 0.01 rad apart.
        let implied_a = pose(c_t + offset_t, c_r + offset_r);
        let implied_b = pose(c_t - offset_t, c_r - offset_r);
        let (h_a, h_b) = (rank5_projector(&mut rng), rank5_projector(&mut rng));
        let mk = |implied, h, rng: &mut StdRng| ArmRequest {
            xdot_nc: random_twist(rng),
            xref: random_twist(rng),
            h,
            implied_object: implied,
        };
        let a = mk(implied_a, h_a, &mut rng);
        let b = mk(implied_b, h_b, &mut rng);

        let off = CoordinatorParams::default();
        let on = CoordinatorParams {
            stress_gain: 3.0,
            ..off
        };
        let plain = cooperate_pair(&off, &a, &b);
        let fed = cooperate_pair(&on, &a, &b);
        assert_eq!(plain.xhat, fed.xhat);
        assert_eq!(plain.weights, fed.weights);

        let mean = mean_pose(&[implied_a, implied_b]);
        for (k, implied) in [implied_a, implied_b].iter().enumerate() {
            let corr = fed.xtilde[k] - plain.xtilde[k];
            let to_mean_t = mean.translation.vector - implied.translation.vector;
            let to_mean_r = versor(&implied.rotation, &mean.rotation);
            let w = corr.fixed_rows::<3>(0);
            let v = corr.fixed_rows::<3>(3);
            assert!(v.dot(&to_mean_t) > 0.0, "arm {k} translation pushed away");
            assert!(w.dot(&to_mean_r) > 0.0, "arm {k} rotation pushed away");
            assert!((v - to_mean_t * 3.0).norm() < 1e-12);
            assert!((w - to_mean_r * 3.0).norm() < 1e-12);
        }

        // Integrating only the corrections for a short step shrinks the disagreement.
        let dt = 0.05;
        let step = |p: &Isometry3<f64>, tw: &Twist| {
            let w = tw.fixed_rows::<3>(0).into_owned();
            let v = tw.fixed_rows::<3>(3).into_owned();
            Isometry3::from_parts(
                Translation3::from(p.translation.vector + v * dt),
                UnitQuaternion::from_scaled_axis(w * dt) * p.rotation,
            )
        };
        let na = step(&implied_a, &(fed.xtilde[0] - plain.xtilde[0]));
        let nb = step(&implied_b, &(fed.xtilde[1] - plain.xtilde[1]));
        let gap_t = |p: &Isometry3<f64>, q: &Isometry3<f64>| {
            (p.translation.vector - q.translation.vector).norm()
        };
        assert!(gap_t(&na, &nb) < gap_t(&implied_a, &implied_b));
        assert!(
            na.rotation.angle_to(&nb.rotation) < implied_a.rotation.angle_to(&implied_b.rotation)
        );

        // With k_s = 0 the implied poses are ignored entirely.
        let together = ArmRequest {
            implied_object: Isometry3::identity(),
            ..a
        };
        let together_b = ArmRequest {
            implied_object: Isometry3::identity(),
            ..b
        };
        assert_eq!(plain, cooperate_pair(&off, &together, &together_b));
    }
}

#[test]
fn three_full_rank_arms_get_the_weighted_mean() {
    let mut rng = StdRng::seed_from_u64(8);
    let params = CoordinatorParams::default();
    for _ in 0..20 {
        let arms: Vec<ArmRequest> = (0..3)
            .map(|_| {
                arm(
                    random_twist(&mut rng),
                    random_twist(&mut rng),
                    M6::identity(),
                )
            })
            .collect();
        let mut w = [0.0; 3];
        let mut xt = [Twist::zeros(); 3];
        let xhat = cooperate(&params, &arms, &mut w, &mut xt);
        let mus: Vec<f64> = arms.iter().map(|a| weight(params.mu0, a)).collect();
        assert_eq!(w.to_vec(), mus);
        let expected = arms
            .iter()
            .zip(&mus)
            .fold(Twist::zeros(), |acc, (a, mu)| acc + a.xdot_nc * *mu)
            / mus.iter().sum::<f64>();
        assert!((xhat - expected).norm() < 1e-12);
        for x in xt {
            assert!((x - expected).norm() < 1e-12);
        }
    }
}

#[test]
fn three_rank_deficient_arms_agree() {
    let mut rng = StdRng::seed_from_u64(9);
    let params = CoordinatorParams::default();
    for _ in 0..50 {
        let arms: Vec<ArmRequest> = (0..3)
            .map(|_| {
                let h = rank5_projector(&mut rng);
                arm(random_twist(&mut rng), random_twist(&mut rng), h)
            })
            .collect();
        let mut w = [0.0; 3];
        let mut xt = [Twist::zeros(); 3];
        cooperate(&params, &arms, &mut w, &mut xt);
        for k in 0..3 {
            assert!((arms[k].h * xt[k] - xt[k]).norm() < 1e-9);
        }
        for k in 0..2 {
            assert!(constraint_residual(&arms[k].h, &arms[k + 1].h, &xt[k], &xt[k + 1]) < 1e-9);
        }
    }
}

#[test]
fn three_arm_stress_feedback_matches_its_definition() {
    let params = CoordinatorParams {
        stress_gain: 1.5,
        ..CoordinatorParams::default()
    };
    let poses = [
        pose(Vector3::new(0.001, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.002)),
        pose(Vector3::new(0.0, 0.001, 0.0), Vector3::new(0.002, 0.0, 0.0)),
        pose(Vector3::new(0.0, 0.0, 0.001), Vector3::new(0.0, 0.002, 0.0)),
    ];
    let arms: Vec<ArmRequest> = poses
        .iter()
        .map(|p| ArmRequest {
            implied_object: *p,
            ..arm(Twist::zeros(), Twist::zeros(), M6::identity())
        })
        .collect();
    let mut w = [0.0; 3];
    let mut xt = [Twist::zeros(); 3];
    cooperate(&params, &arms, &mut w, &mut xt);
    let mean = mean_pose(&poses);
    for (p, x) in poses.iter().zip(xt) {
        let to_mean = mean.translation.vector - p.translation.vector;
        assert!((x.fixed_rows::<3>(3) - to_mean * 1.5).norm() < 1e-15);
        assert!((x.fixed_rows::<3>(0) - versor(&p.rotation, &mean.rotation) * 1.5).norm() < 1e-15);
    }
}

#[test]
fn two_arms_through_cooperate_equal_cooperate_pair() {
    let mut rng = StdRng::seed_from_u64(10);
    let params = CoordinatorParams {
        mu0: 1e-3,
        stress_gain: 0.7,
    };
    for _ in 0..50 {
        let mut a = arm(
            random_twist(&mut rng),
            random_twist(&mut rng),
            rank5_projector(&mut rng),
        );
        let mut b = arm(
            random_twist(&mut rng),
            random_twist(&mut rng),
            rank5_projector(&mut rng),
        );
        a.implied_object = pose(
            random_twist(&mut rng).fixed_rows::<3>(0).into(),
            Vector3::new(0.1, 0.0, 0.0),
        );
        b.implied_object = pose(
            random_twist(&mut rng).fixed_rows::<3>(0).into(),
            Vector3::new(0.0, 0.1, 0.0),
        );
        let pair = cooperate_pair(&params, &a, &b);
        let mut w = [0.0; 2];
        let mut xt = [Twist::zeros(); 2];
        let xhat = cooperate(&params, &[a, b], &mut w, &mut xt);
        assert_eq!(xhat, pair.xhat);
        assert_eq!(w, pair.weights);
        assert_eq!(xt, pair.xtilde);
    }
}

#[test]
#[should_panic(expected = "at least two arms")]
fn one_arm_is_refused() {
    let a = arm(Twist::zeros(), Twist::zeros(), M6::identity());
    cooperate(
        &CoordinatorParams::default(),
        &[a],
        &mut [0.0],
        &mut [Twist::zeros()],
    );
}
