//! The MuJoCo world (feature `mujoco`): its frames are the kinematic model's, it holds
//! still, it resumes bit for bit, it allocates nothing per tick, and a bad model is an
//! error.

use nalgebra::SVector;
use tandem_messages::{Command, MissionPhase};
use tandem_missions::RobotModel;
use tandem_plant::mujoco::MujocoWorld;
use tandem_plant::{World, WorldError};
use tandem_robots::panda::PandaFrame;

fn world() -> (tandem_missions::Mission, MujocoWorld) {
    let m = tandem_testkit::mission("cooperative_mujoco");
    let w = MujocoWorld::new(&m).unwrap();
    (m, w)
}

fn command(robot: u32, tick: u64, qdot: [f64; 7]) -> Option<Command> {
    let mut c = Command {
        robot,
        qdot,
        ..Command::default()
    };
    c.header.tick = tick;
    Some(c)
}

#[test]
fn the_tool_bodies_are_the_kinematic_models_tool_frames() {
    let (m, mut w) = world();
    // At the start and after some motion: MuJoCo's chain from the URDF is the DH chain.
    for k in 0..2 {
        for (i, r) in m.robots.iter().enumerate() {
            let RobotModel::Panda(p) = &r.model else {
                panic!("pandas")
            };
            let q = SVector::<f64, 7>::from(w.state().robots[i].q);
            let dh = p.pose(&q, PandaFrame::Tool);
            let mj = w.tool_pose(i);
            let d = (dh.translation.vector - mj.translation.vector).norm();
            let a = dh.rotation.angle_to(&mj.rotation);
            assert!(d < 1e-12 && a < 1e-9, "tick {k} arm {i}: {d} m, {a} rad");
        }
        let v = [0.3, -0.2, 0.1, 0.2, -0.3, 0.2, 0.4];
        for t in 0..200 {
            w.step(&[command(0, t, v), command(1, t, v)]);
        }
    }
}

#[test]
fn held_the_arms_stay_put_and_the_object_stays_on_its_stand() {
    let (_, mut w) = world();
    let q0 = w.state().robots[0].q;
    let o0 = w.state().object.position;
    for _ in 0..500 {
        w.step(&[None, None]);
    }
    let s = w.state();
    for (j, (q, q0)) in s.robots[0].q.iter().zip(q0).enumerate() {
        assert!((q - q0).abs() < 1e-3, "joint {j} drifted");
    }
    // The stand is a weld: soft (MuJoCo's default softness), it sags under the weight.
    assert!(
        (s.object.position[2] - o0[2]).abs() < 1e-3,
        "{:?}",
        s.object.position
    );
    assert_eq!(s.robots[1].held, 1);
    assert_eq!(w.faults().len(), 2, "both held without a command");
}

/// Drives the world `ticks` ticks: both arms on one velocity, grasped from tick 50.
fn drive(w: &mut MujocoWorld, from: u64, to: u64) {
    for t in from..to {
        let mut ph = MissionPhase::default();
        ph.header.tick = t;
        ph.grasped = u8::from(t >= 50);
        w.follow(&ph);
        let v = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05 * (t as f64 * 0.01).sin()];
        let mut v1 = v;
        v1[0] = 0.02;
        w.step(&[command(0, t, v), command(1, t, v1)]);
    }
}

#[test]
fn a_world_restored_from_a_state_steps_on_bit_for_bit() {
    let (m, mut w) = world();
    drive(&mut w, 0, 120);
    let checkpoint = *w.state();
    assert_eq!(checkpoint.object.attached, 1);
    assert!(checkpoint.physics.len > 0);
    drive(&mut w, 120, 300);
    let mut resumed = MujocoWorld::new(&m).unwrap();
    resumed.restore(&checkpoint).unwrap();
    drive(&mut resumed, 120, 300);
    assert_eq!(resumed.state(), w.state());
    assert!(w.state().grasp_force.max_internal_n > 0.0, "the welds pull");
}

#[test]
fn a_checkpoint_of_another_world_is_an_error() {
    let (_, mut w) = world();
    let mut bad = *w.state();
    bad.physics.len -= 1;
    assert!(matches!(
        w.restore(&bad),
        Err(WorldError::Checkpoint { .. })
    ));
    let kinematic = tandem_plant::Plant::new(&tandem_testkit::mission("cooperative"));
    let e = w.restore(kinematic.state()).unwrap_err();
    assert!(e.to_string().contains("holds 0 values"), "{e}");
}

#[test]
fn a_model_mujoco_refuses_is_an_error_that_says_why() {
    let m = tandem_testkit::mission("cooperative_mujoco");
    let e = MujocoWorld::from_mjcf(
        &m,
        "<mujoco><worldbody><body><joint type=\"nonsense\"/></body></worldbody></mujoco>",
    )
    .unwrap_err();
    assert!(matches!(e, WorldError::Model { .. }), "{e}");
    assert!(e.to_string().contains("nonsense"), "{e}");
}

#[test]
fn a_step_allocates_nothing() {
    let (_, mut w) = world();
    drive(&mut w, 0, 60);
    let n = tandem_testkit::allocations_in(|| drive(&mut w, 60, 200));
    assert_eq!(n, 0);
}
