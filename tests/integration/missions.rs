//! The shipped missions, run in process: they complete, and they behave as the report says.

use tandem::sim::{Simulation, Summary};
use tandem_missions::Mission;

use crate::common::config;

fn load(name: &str, overrides: &[&str]) -> Mission {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Mission::load(config(name), &overrides).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs a mission, calling `f` on every tick.
fn run(mission: Mission, mut f: impl FnMut(&tandem::sim::Tick)) -> Summary {
    Simulation::new(mission)
        .expect("supported mission")
        .run(|t| f(t))
        .expect("the run")
}

#[test]
fn every_shipped_mission_completes_inside_its_joint_limits() {
    for name in [
        "uvms_nodule",
        "bimanual",
        "cooperative",
        "cooperative_course",
    ] {
        let mission = load(name, &[]);
        let n_actions = mission.actions.len();
        let mut sim = Simulation::new(mission).unwrap();
        let s = sim.run(|_| {}).unwrap();
        assert_eq!(
            sim.waited_ns(),
            0,
            "{name}: no process waited for a timeout"
        );
        assert!(s.completed, "{name} did not complete: {s:?}");
        assert_eq!(s.actions.len(), n_actions, "{name}: every action runs");
        assert_eq!(
            s.max_joint_limit_violation_rad, 0.0,
            "{name} left its joint limits"
        );
        assert!(s.actions.windows(2).all(|w| w[0].start_s < w[1].start_s));
    }
}

#[test]
fn uvms_stays_high_while_navigating_aligns_before_landing_and_reaches_the_nodule() {
    let mission = load("uvms_nodule", &[]);
    let nodule = mission.world.nodule.unwrap();
    let alignment = mission.task_index("alignment").unwrap();
    let navigate = 0;
    let landing = mission
        .actions
        .iter()
        .position(|a| a.name == "landing")
        .unwrap() as u32;
    let mut lowest_navigating = f64::INFINITY;
    let mut misalignment_when_low: Option<f64> = None;
    let mut final_tool = None;
    let uvms = tandem_robots::uvms::Uvms::default();
    let s = run(mission, |t| {
        let r = &t.state.robots[0];
        if t.phase.action == navigate {
            lowest_navigating = lowest_navigating.min(r.altitude);
        }
        // "Landed" once below 1 m: by then it must be aligned to the nodule.
        if t.phase.action >= landing && r.altitude < 1.0 && misalignment_when_low.is_none() {
            misalignment_when_low = Some(t.outcomes[alignment].error);
        }
        let q = nalgebra::SVector::<f64, 7>::from(r.q);
        let v = tandem_robots::uvms::VehiclePose::from_eta(r.vehicle);
        final_tool = Some(uvms.tool_pose(&q, &v).translation.vector);
    });
    assert!(s.completed);
    assert!(
        lowest_navigating >= 1.0,
        "dipped to {lowest_navigating} m while navigating"
    );
    let m = misalignment_when_low.expect("it lands");
    assert!(m < 0.1, "misaligned by {m} rad when landing");
    let miss = (final_tool.unwrap() - nodule).norm();
    assert!(miss < 0.01, "tool ends {miss} m from the nodule");
}

#[test]
fn alignment_gain_study_matches_the_report() {
    // 0.01 never finishes aligning in the time limit; 0.8 lands sooner than 0.2.
    let slow = run(load("uvms_nodule", &["tasks.alignment.gain=0.01"]), |_| {});
    assert!(!slow.completed);
    assert_eq!(slow.actions.last().unwrap().name, "alignment");
    let start_of = |s: &Summary, a: &str| s.actions.iter().find(|x| x.name == a).unwrap().start_s;
    let mid = run(load("uvms_nodule", &["tasks.alignment.gain=0.2"]), |_| {});
    let fast = run(load("uvms_nodule", &["tasks.alignment.gain=0.8"]), |_| {});
    assert!(start_of(&fast, "landing") < start_of(&mid, "landing"));
}

#[test]
fn bimanual_rigid_grasp_holds_and_left_joint_limits_engage_in_the_third_action() {
    let mission = load("bimanual", &[]);
    let jl_left = mission.task_index("joint_limits_left").unwrap();
    let mut engaged = 0.0f64;
    let s = run(mission, |t| {
        if t.phase.action == 2 {
            engaged = engaged.max(t.outcomes[jl_left].activation);
        }
    });
    assert!(s.completed);
    let stress = s.grasp_stress.unwrap();
    assert!(
        stress.max_position_m <= 1e-4,
        "grasp stress {} m",
        stress.max_position_m
    );
    assert!(
        engaged > 0.5,
        "left joint limits only reached activation {engaged}"
    );
}

#[test]
fn cooperative_weights_favour_the_arm_held_back_and_stress_stays_under_a_tenth_of_a_mm() {
    let mission = load("cooperative", &[]);
    let jl_left = mission.task_index("joint_limits_left").unwrap();
    let (mut held_ticks, mut favoured) = (0, 0);
    let s = run(mission, |t| {
        if let Some(c) = t.coop {
            if t.outcomes[jl_left].activation > 0.3 {
                held_ticks += 1;
                if c.weights[0] > c.weights[1] {
                    favoured += 1;
                }
            }
        }
    });
    assert!(s.completed);
    assert!(
        held_ticks > 50,
        "the left arm's joint limits must hold it back for a while"
    );
    assert_eq!(
        favoured, held_ticks,
        "the held-back arm must get the larger weight"
    );
    let stress = s.grasp_stress.unwrap();
    assert!(
        stress.max_position_m <= 1e-4,
        "grasp stress {} m",
        stress.max_position_m
    );
}

#[test]
fn activations_are_continuous_across_smooth_transitions() {
    for name in ["uvms_nodule", "cooperative", "bimanual"] {
        let mission = load(name, &[]);
        let binary: Vec<bool> = mission
            .actions
            .iter()
            .map(|a| a.transition == tandem_tpik::TransitionShape::Binary)
            .collect();
        let dt = mission.dt;
        let mut prev: Option<(u32, Vec<f64>)> = None;
        let mut worst = 0.0f64;
        run(mission, |t| {
            let now: Vec<f64> = t.outcomes.iter().map(|o| o.activation).collect();
            if let Some((action, before)) = &prev {
                // A switch into a binary action may step; everything else must be smooth.
                let binary_switch = *action != t.phase.action && binary[t.phase.action as usize];
                if !binary_switch {
                    for (a, b) in now.iter().zip(before) {
                        worst = worst.max((a - b).abs());
                    }
                }
            }
            prev = Some((t.phase.action, now));
        });
        // A switch without blending steps a factor by up to 1. A 2 s cosine blend moves it
        // at most pi/4 per second (0.004 per 5 ms tick); inequality tasks add their own rate
        // (seen: up to 0.015). 0.05 leaves room for those and none for a step.
        assert!(
            worst < 0.05,
            "{name}: an activation jumped by {worst} in one tick of {dt} s"
        );
    }
}

#[test]
fn a_run_is_deterministic() {
    let trace = |name: &str| {
        let mut states = Vec::new();
        let s = run(load(name, &[]), |t| states.push(t.state.robots[0].q));
        (s, states)
    };
    for name in ["cooperative", "uvms_nodule"] {
        let (a, qa) = trace(name);
        let (b, qb) = trace(name);
        assert_eq!(a, b);
        assert_eq!(
            qa, qb,
            "{name}: the same config gives bit-identical trajectories"
        );
    }
}

#[test]
fn the_rigid_grasp_scale_is_applied() {
    // A field the schema accepts must change something: scale 1 and the shipped 10 differ.
    let stress = |overrides: &[&str]| {
        run(load("bimanual", overrides), |_| {})
            .grasp_stress
            .unwrap()
            .max_position_m
    };
    let (one, ten) = (stress(&["tasks.rigid_grasp.scale=1"]), stress(&[]));
    assert!(one != ten, "scale ignored: {one} == {ten}");
    assert!(ten <= 1e-4 && one <= 1e-4);
}
