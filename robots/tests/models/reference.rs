//! Forward kinematics and Jacobians against the independent samples in tests/data/reference.

use nalgebra::{Isometry3, Matrix3, SVector, Vector3};
use serde::Deserialize;
use tandem_robots::panda::{Panda, PandaFrame};
use tandem_robots::robust::RobustArm;
use tandem_robots::Jacobian;

const PANDA_FK: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../tests/data/reference/panda_fk.json"
);
const ROBUST_FK: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../tests/data/reference/robust_arm_fk.json"
);

/// The references are printed with 12 decimals: the rounding alone is <= 5e-13.
const TOL: f64 = 1e-9;

#[derive(Deserialize)]
struct FrameSample {
    position: [f64; 3],
    rotation: [[f64; 3]; 3],
    jacobian_linear: [[f64; 7]; 3],
    jacobian_angular: [[f64; 7]; 3],
}

#[derive(Deserialize)]
struct PandaSample {
    q: [f64; 7],
    flange: FrameSample,
    tool: FrameSample,
}

#[derive(Deserialize)]
struct PandaFile {
    samples: Vec<PandaSample>,
}

#[derive(Deserialize)]
struct RobustSample {
    q: [f64; 7],
    #[serde(flatten)]
    frame: FrameSample,
}

#[derive(Deserialize)]
struct RobustFile {
    samples: Vec<RobustSample>,
}

fn load<T: for<'de> Deserialize<'de>>(path: &str) -> T {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {path}: {e}"))
}

/// Max absolute error of pose and Jacobian against one sample: (position, rotation,
/// Jacobian linear, Jacobian angular).
fn errors(pose: &Isometry3<f64>, jac: &Jacobian<7>, s: &FrameSample) -> [f64; 4] {
    let p_ref = Vector3::from(s.position);
    let r_ref = Matrix3::from_fn(|i, j| s.rotation[i][j]);
    let r = pose.rotation.to_rotation_matrix();
    let mut e_lin: f64 = 0.0;
    let mut e_ang: f64 = 0.0;
    for i in 0..3 {
        for c in 0..7 {
            e_ang = e_ang.max((jac[(i, c)] - s.jacobian_angular[i][c]).abs());
            e_lin = e_lin.max((jac[(3 + i, c)] - s.jacobian_linear[i][c]).abs());
        }
    }
    [
        (pose.translation.vector - p_ref).amax(),
        (r.matrix() - r_ref).amax(),
        e_lin,
        e_ang,
    ]
}

fn report(name: &str, worst: &[f64; 4]) {
    println!(
        "{name}: max |err| position {:.2e}, rotation {:.2e}, J linear {:.2e}, J angular {:.2e}",
        worst[0], worst[1], worst[2], worst[3]
    );
    for (what, e) in ["position", "rotation", "J linear", "J angular"]
        .iter()
        .zip(worst)
    {
        assert!(*e < TOL, "{name} {what}: max error {e:e} >= {TOL:e}");
    }
}

#[test]
fn panda_reference_path_resolves() {
    assert!(
        std::path::Path::new(PANDA_FK).is_file(),
        "missing {PANDA_FK}"
    );
    assert!(
        std::path::Path::new(ROBUST_FK).is_file(),
        "missing {ROBUST_FK}"
    );
}

#[test]
fn panda_flange_and_tool_match_reference() {
    let file: PandaFile = load(PANDA_FK);
    assert!(!file.samples.is_empty());
    let panda = Panda::default();
    for (frame, name) in [(PandaFrame::Flange, "flange"), (PandaFrame::Tool, "tool")] {
        let mut worst = [0.0f64; 4];
        for s in &file.samples {
            let q = SVector::<f64, 7>::from(s.q);
            let fs = match frame {
                PandaFrame::Flange => &s.flange,
                _ => &s.tool,
            };
            // Base = world, so base and world functions must agree with the reference.
            let (pose_b, jac_b) = panda.jacobian_in_base(&q, frame);
            let (pose_w, jac_w) = panda.jacobian(&q, frame);
            let pose_only = panda.pose_in_base(&q, frame);
            for (p, j) in [(&pose_b, &jac_b), (&pose_w, &jac_w), (&pose_only, &jac_b)] {
                let e = errors(p, j, fs);
                for k in 0..4 {
                    worst[k] = worst[k].max(e[k]);
                }
            }
        }
        report(&format!("panda {name}"), &worst);
    }
}

#[test]
fn robust_arm_matches_reference() {
    let file: RobustFile = load(ROBUST_FK);
    assert!(!file.samples.is_empty());
    let arm = RobustArm::default();
    let mut worst = [0.0f64; 4];
    for s in &file.samples {
        let q = SVector::<f64, 7>::from(s.q);
        let (pose, jac) = arm.jacobian(&q);
        let pose_only = arm.pose(&q);
        for p in [&pose, &pose_only] {
            let e = errors(p, &jac, &s.frame);
            for k in 0..4 {
                worst[k] = worst[k].max(e[k]);
            }
        }
    }
    report("robust arm", &worst);
}

/// The second Robust sample lists q7 = -1.57079632679 (pi/2 cut to 11 decimals, 4.9e-12
/// off); its rotation was evaluated at the exact -pi/2 (the mission start), so with the
/// exact value the rotation matches to the printed precision.
#[test]
fn robust_start_sample_uses_exact_half_pi() {
    let file: RobustFile = load(ROBUST_FK);
    let s = &file.samples[1];
    assert!((s.q[6] + std::f64::consts::FRAC_PI_2).abs() < 1e-10);
    let q = SVector::<f64, 7>::from(tandem_robots::ROBUST_START_Q);
    assert!((q - SVector::<f64, 7>::from(s.q)).amax() < 1e-10);
    let (pose, jac) = RobustArm::default().jacobian(&q);
    let e = errors(&pose, &jac, &s.frame);
    println!("robust start (exact -pi/2): {e:?}");
    assert!(e.iter().all(|e| *e < 1e-12), "{e:?}");
}
