//! A plant step allocates nothing: the real-time loop steps it every tick.

use tandem_messages::{Command, MissionPhase};
use tandem_plant::Plant;
use tandem_testkit::{allocations_in, command, mission};

fn commands(tick: u64, v: f64) -> [Option<Command>; 2] {
    std::array::from_fn(|r| Some(command(r as u32, tick, v)))
}

#[test]
fn a_cooperative_step_with_the_object_held_allocates_nothing() {
    let mission = mission("cooperative");
    let mut plant = Plant::new(&mission);
    let mut phase = MissionPhase {
        grasped: 1,
        ..MissionPhase::default()
    };
    // Warm up (the grasp is taken on the first follow).
    plant.follow(&phase);
    plant.step(&commands(0, 0.01));
    assert_eq!(plant.state().object.attached, 1);
    for k in 1..50 {
        phase.header.tick = k;
        // Too fast every 5th tick: scaled, a fault; a missing arm every 7th.
        let v = if k % 5 == 0 { 10.0 } else { 0.01 };
        let mut c = commands(k, v);
        if k % 7 == 0 {
            c[1] = None;
        }
        let n = allocations_in(|| {
            plant.follow(&phase);
            plant.step(&c);
        });
        assert_eq!(n, 0, "tick {k}: {} faults", plant.faults().len());
    }
    assert!(plant.state().max_stress_position_m.is_finite());
}
