//! The Panda's DH frames against the vendored franka_description URDF: DH frame `i` is
//! `panda_link{i}`, so `tandem view` and the recording draw the URDF's meshes on them.

use nalgebra::{Isometry3, SVector, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use tandem_robots::panda::{Panda, PandaFrame};

const URDF: &str = tandem_robots::model::PANDA_URDF;

/// The three numbers of attribute `name` in `tag`.
fn triple(tag: &str, name: &str) -> Vector3<f64> {
    let start = tag.find(&format!("{name}=\"")).expect(name) + name.len() + 2;
    let end = start + tag[start..].find('"').unwrap();
    let v: Vec<f64> = tag[start..end]
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    Vector3::new(v[0], v[1], v[2])
}

/// The `<origin>` of joint `name`: its pose in the parent link at joint angle 0.
fn joint_origin(name: &str) -> Isometry3<f64> {
    let joint = URDF.find(&format!("<joint name=\"{name}\"")).expect(name);
    let origin = joint + URDF[joint..].find("<origin").unwrap();
    let tag = &URDF[origin..origin + URDF[origin..].find("/>").unwrap()];
    let rpy = triple(tag, "rpy");
    Isometry3::from_parts(
        Translation3::from(triple(tag, "xyz")),
        UnitQuaternion::from_euler_angles(rpy.x, rpy.y, rpy.z),
    )
}

#[test]
fn dh_frames_are_the_urdf_links_and_the_flange_its_link8() {
    let panda = Panda::default();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let mut worst = 0.0_f64;
    for _ in 0..100 {
        let q = SVector::<f64, 7>::from_fn(|i, _| rng.random_range(panda.q_min[i]..panda.q_max[i]));
        let links = panda.links_in_base(&q);
        let mut urdf = Isometry3::identity();
        for (i, link) in links.iter().enumerate() {
            let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q[i]);
            urdf = urdf * joint_origin(&format!("panda_joint{}", i + 1)) * turn;
            worst = worst.max((urdf.to_homogeneous() - link.to_homogeneous()).abs().max());
        }
        let link8 = urdf * joint_origin("panda_joint8");
        let flange = panda.pose_in_base(&q, PandaFrame::Flange);
        worst = worst.max(
            (link8.to_homogeneous() - flange.to_homogeneous())
                .abs()
                .max(),
        );
        let link7 = panda.pose_in_base(&q, PandaFrame::Link7);
        assert_eq!(link7, links[6], "links_in_base and pose_in_base walk alike");
    }
    assert!(worst < 1e-12, "largest difference {worst:e}");
}
