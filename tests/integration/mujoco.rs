//! The MuJoCo plant (feature `mujoco`, docs/PHYSICS.md): a lockstep launch equals `tandem
//! sim` bit for bit, also through a plant kill (the checkpoint holds MuJoCo's state) and
//! replays identical; the physics is live (an arm held still strains the grasp); a
//! controller killed in real time is survived with the force reported.

use std::process::Command;
use std::time::Duration;

use tandem::sim::Simulation;
use tandem_messages::topics::Owned;
use tandem_missions::Mission;
use tandem_runfiles::LaunchSummary;

use crate::common::{self, config, launch, realtime_slot, summary};
use crate::link::Cut;
use crate::xhost;

const CONFIG: &str = "cooperative_mujoco";

fn run_dir(name: &str) -> std::path::PathBuf {
    common::run_dir("mujoco", name)
}

/// Launches CONFIG with `extra`, expects success, returns the summary.
fn launched(dir: &std::path::Path, extra: &[&str]) -> LaunchSummary {
    let out = launch(CONFIG, dir, extra).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    summary(dir)
}

#[test]
fn a_lockstep_launch_equals_tandem_sim_and_replays_identical() {
    let dir = run_dir("lockstep");
    let s = launched(&dir, &[]);
    assert!(s.summary.completed, "{:?}", s.summary);
    common::assert_same_as_sim(CONFIG, &s);
    let force = s
        .summary
        .grasp_force
        .expect("a physics plant reports forces");
    assert!(force.max_internal_n > 0.0 && force.p99_internal_n <= force.max_internal_n * 1.03);
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["replay"])
        .arg(&dir)
        .args(["--process", "plant"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "replay: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_killed_plant_resumes_from_its_checkpoint_bit_for_bit() {
    let dir = run_dir("plant-kill");
    let s = launched(&dir, &["--no-record", "--inject", "kill:plant@8.0"]);
    let plant = s
        .processes
        .iter()
        .find(|p| p.name.to_string() == "plant")
        .unwrap();
    assert_eq!(plant.restarts, 1, "{plant:?}");
    // Exact resume: MuJoCo's whole state was in the checkpoint.
    common::assert_same_as_sim(CONFIG, &s);
}

/// The in-process run, with robot `held`'s commands zeroed from `from_s` for `for_s`:
/// the run's forces, and the largest internal force from `from_s` for a second.
fn held_run(
    held: Option<u32>,
    from_s: f64,
    for_s: f64,
) -> (tandem_missions::summary::GraspForceSummary, f64) {
    let mission = Mission::load(config(CONFIG), &[]).unwrap();
    let dt = mission.dt;
    let mut sim = Simulation::new(mission).unwrap();
    let (a, b) = ((from_s / dt) as u64, ((from_s + for_s) / dt) as u64);
    if let Some(robot) = held {
        sim.tamper(move |m| {
            if let Owned::Command(c) = m {
                if c.robot == robot && (a..b).contains(&c.header.tick) {
                    c.qdot = [0.0; 7];
                }
            }
        });
    }
    let mut window = 0.0f64;
    let s = sim
        .run(|t| {
            if (from_s..from_s + 1.0).contains(&t.state.time_s) {
                window = window.max(t.state.grasp_force.internal_n);
            }
        })
        .unwrap();
    assert!(s.completed, "{s:?}");
    (s.grasp_force.expect("forces"), window)
}

#[test]
fn an_arm_held_still_mid_transport_strains_the_grasp_many_times_over() {
    // Mid-transport (the grasping action runs from about 3.2 s to 6.8 s): the right arm
    // commanded still for 0.5 s while the left one carries on.
    let (free, free_window) = held_run(None, 5.0, 0.5);
    let (held, held_window) = held_run(Some(1), 5.0, 0.5);
    // The numbers docs/PHYSICS.md quotes (`-- --nocapture`).
    eprintln!("5-6 s: {held_window} N held, {free_window} N fault-free; run {held:?}");
    assert!(
        held_window > 10.0 * free_window,
        "{held_window} N held, {free_window} N fault-free"
    );
    assert!(
        held.max_internal_n > free.max_internal_n,
        "{held:?} {free:?}"
    );
}

#[test]
fn a_controller_killed_in_real_time_is_survived_with_its_force_reported() {
    let _rt = realtime_slot();
    let dir = run_dir("realtime-kill");
    let s = launched(
        &dir,
        &[
            "--mode",
            "realtime",
            "--no-record",
            "--inject",
            "kill:controller.right@5.0",
        ],
    );
    assert!(s.summary.completed, "{:?}", s.summary);
    let f = &s.faults[0];
    assert!(f.mission_completed && f.restart_ms.is_some(), "{f:?}");
    let force = f
        .max_internal_force_n
        .expect("the force while the arms were held");
    assert!(force.is_finite() && force > 0.0, "{f:?}");
    assert!(s.summary.grasp_force.unwrap().max_internal_n >= force);
}

/// Bytes the link carries from `base` to `right` per tick with this plant, about: its
/// physics block is not empty, so more of the state crosses than the kinematic plant's,
/// with the phase and the cooperative velocity (measured through the link: 26.9 MB in the
/// 11,291 ticks of a real-time run, 2,385 B per tick).
const DOWN_PER_TICK: f64 = 2_400.0;

/// A lease (3 s) longer than the whole state takes to fill the sockets of a blackholed
/// link (about 2 s here), so that a write blocks before the session expires: the wedge
/// of docs/DEPLOY.md.
const LEASE_AFTER_THE_SOCKETS_FILL: &str =
    "{ transport: { link: { tx: { lease: 3000, keep_alive: 4 } } } }";

#[test]
fn across_hosts_a_cut_that_wedges_a_bridge_is_survived() {
    crate::xhost::needs_unshare!();
    let _rt = realtime_slot();
    // Without the bridge's watch on its writes, the hosts never met again and the run
    // stopped at its limit; with it, the wedged bridge ends and comes back.
    let at = (6.0 * 1000.0 * DOWN_PER_TICK) as u64;
    let zenoh = Some(LEASE_AFTER_THE_SOCKETS_FILL);
    let (dir, link) =
        xhost::mission_across_a_link(CONFIG, ("mujoco-wedge", 7), (xhost::REALTIME, zenoh), |l| {
            l.cut_after(at, Cut::Blackhole, Duration::from_secs(8));
        });
    // The welds' compliance: the fault-free run's stress is 0.85 mm already, so the
    // kinematic plant's 1 mm leaves no room for the transient; a machine under load gave
    // 1.1 and 1.25 mm (11.9 and 14.3 N). With dynamics the grasp's measure is the
    // internal force: at most the goal for a fault, 20 N (docs/PHYSICS.md).
    xhost::assert_held_through_the_cut(&dir, &link, 2e-3);
    let force = xhost::summary(&dir).summary.grasp_force.expect("forces");
    assert!(force.max_internal_n <= 20.0, "{force:?}");
    assert!(link.connections >= 2, "no reconnection: {link:?}");
    let restarts: Vec<(String, u32)> = xhost::summary(&dir)
        .processes
        .iter()
        .map(|p| (p.name.to_string(), p.restarts))
        .collect();
    // Whether a write blocked past the limit depends on the machine's socket buffers.
    eprintln!("restarts on base: {restarts:?}");
}
