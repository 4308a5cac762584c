//! The plant integrates good commands and refuses bad ones.

use tandem_messages::{Command, MissionPhase};
use tandem_plant::{FaultKind, Plant};
use tandem_testkit::mission;

/// A command of `robot` (tick 0) moving its joints at `qdot`.
fn command(robot: u32, qdot: [f64; 7]) -> Option<Command> {
    Some(Command {
        qdot,
        ..tandem_testkit::command(robot, 0, 0.0)
    })
}

#[test]
fn integrates_joint_velocities_with_explicit_euler() {
    let m = mission("cooperative_course");
    let mut plant = Plant::new(&m);
    let q0 = plant.robot(0).q;
    let qdot = [0.1, -0.2, 0.3, 0.0, 0.05, 0.0, -0.1];
    plant.step(&[command(0, qdot), command(1, [0.0; 7])]);
    for j in 0..7 {
        assert_eq!(plant.robot(0).q[j], q0[j] + qdot[j] * m.dt);
    }
    assert_eq!(plant.state().header.tick, 1);
    assert!(plant.faults().is_empty());
}

#[test]
fn a_non_finite_command_is_never_integrated() {
    let m = mission("cooperative_course");
    let mut plant = Plant::new(&m);
    let q0 = plant.robot(0).q;
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut qdot = [0.1; 7];
        qdot[3] = bad;
        plant.step(&[command(0, qdot), command(1, [0.0; 7])]);
        assert_eq!(plant.robot(0).q, q0, "robot moved on a {bad} command");
        assert_eq!(plant.robot(0).held, 1);
        assert_eq!(plant.faults()[0].kind, FaultKind::NonFinite);
    }
}

#[test]
fn a_too_fast_command_is_scaled_as_a_whole_to_the_limits() {
    let m = mission("cooperative_course");
    let mut plant = Plant::new(&m);
    let q0 = plant.robot(0).q;
    let qdot = [4.35, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0]; // joint 1 at twice its 2.175 rad/s
    plant.step(&[command(0, qdot), command(1, [0.0; 7])]);
    let applied: Vec<f64> = (0..7)
        .map(|j| (plant.robot(0).q[j] - q0[j]) / m.dt)
        .collect();
    assert!((applied[0] - 2.175).abs() < 1e-9, "{applied:?}");
    assert!(
        (applied[1] - 0.5).abs() < 1e-9,
        "direction kept: {applied:?}"
    );
    assert!((applied[6] + 0.5).abs() < 1e-9);
    let f = plant.faults()[0];
    assert_eq!(f.kind, FaultKind::Saturated);
    assert!((f.scale - 0.5).abs() < 1e-12);
}

#[test]
fn a_missing_command_holds_the_robot() {
    let m = mission("cooperative_course");
    let mut plant = Plant::new(&m);
    let q1 = plant.robot(1).q;
    plant.step(&[command(0, [0.1; 7]), None]);
    assert_eq!(plant.robot(1).q, q1);
    assert_eq!(plant.robot(1).held, 1);
    assert_eq!(plant.faults()[0].kind, FaultKind::Missing);
}

#[test]
fn grasp_stress_measures_how_far_the_implied_object_poses_drift_apart() {
    let m = mission("cooperative_course");
    let mut plant = Plant::new(&m);
    plant.follow(&MissionPhase {
        grasped: 1,
        ..MissionPhase::default()
    });
    assert_eq!(plant.state().object.attached, 1);
    plant.step(&[command(0, [0.0; 7]), command(1, [0.0; 7])]);
    assert!(
        plant.state().object.stress_position_m < 1e-12,
        "rounding only"
    );
    // Only the left arm moves: the object poses the arms imply separate.
    plant.step(&[
        command(0, [0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0]),
        command(1, [0.0; 7]),
    ]);
    let s = plant.state().object.stress_position_m;
    assert!(s > 1e-4 && s < 1e-2, "stress {s}");
}

#[test]
fn the_vehicle_integrates_and_its_altitude_follows_the_flat_seabed() {
    let m = mission("uvms_nodule");
    let mut plant = Plant::new(&m);
    let z0 = plant.robot(0).vehicle[2];
    assert_eq!(plant.robot(0).altitude, z0 - m.world.seabed_z);
    // Down along the vehicle z.
    let cmd = Command {
        vehicle: [0.0, 0.0, -1.0, 0.0, 0.0, 0.0],
        ..Command::default()
    };
    plant.step(&[Some(cmd)]);
    let r = plant.robot(0);
    assert!(r.vehicle[2] < z0);
    assert!((r.altitude - (r.vehicle[2] - m.world.seabed_z)).abs() < 1e-12);
}

#[test]
fn a_plant_resumed_from_its_last_state_continues_the_same_world() {
    let m = mission("cooperative");
    let mut plant = Plant::new(&m);
    plant.follow(&MissionPhase {
        grasped: 1,
        ..MissionPhase::default()
    });
    // Different motions: the implied object poses drift apart (stress to carry over).
    let (left, right) = (
        [0.2, -0.1, 0.05, 0.1, 0.0, 0.3, -0.2],
        [0.0, 0.1, 0.0, -0.1, 0.0, 0.0, 0.1],
    );
    let step = |p: &mut Plant| p.step(&[command(0, left), command(1, right)]);
    for _ in 0..50 {
        step(&mut plant);
    }
    let mut resumed = Plant::resume(&m, plant.state());
    for _ in 0..50 {
        step(&mut plant);
        step(&mut resumed);
    }
    // Bit for bit: the state is a complete checkpoint of the world.
    assert_eq!(plant.state(), resumed.state());
    assert!(
        plant.state().object.stress_position_m > 1e-4,
        "the arms moved apart: stress is carried over"
    );
}
