//! The MuJoCo plant's step, measured (docs/BENCHMARKS.md, "The MuJoCo plant"): one tick
//! of the cooperative world (two Pandas, the object held by two welds, 1 ms), the whole
//! `World::step` (the commands checked, `mj_step`, the weld forces read, the positions
//! brought up to date, the checkpoint written), timed tick by tick.
//!
//! `cargo bench --features mujoco --bench physics`: 5 runs of 20,000 ticks, p50, p99 and
//! max of each.

use std::time::Instant;

use tandem_messages::{Command, MissionPhase};
use tandem_plant::mujoco::MujocoWorld;
use tandem_plant::World;

fn command(robot: u32, tick: u64) -> Option<Command> {
    let mut c = Command {
        robot,
        ..Command::default()
    };
    c.header.tick = tick;
    // A slow sway of both arms' last joints: the welds stay loaded.
    c.qdot[6] = 0.2 * (tick as f64 * 0.002).sin();
    c.qdot[0] = 0.05 * (tick as f64 * 0.001).cos();
    Some(c)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() as f64 * p).ceil() as usize).clamp(1, sorted.len()) - 1]
}

fn main() {
    let config = format!(
        "{}/configs/cooperative_mujoco.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mission = tandem_missions::Mission::load(config, &[]).expect("the shipped config");
    println!("run  ticks   p50 (us)  p99 (us)  max (us)");
    for run in 1..=5 {
        let mut w = MujocoWorld::new(&mission).expect("the model");
        let mut phase = MissionPhase {
            grasped: 1,
            ..MissionPhase::default()
        };
        let mut us = Vec::with_capacity(20_000);
        for t in 0..20_000u64 {
            phase.header.tick = t;
            w.follow(&phase);
            let c = [command(0, t), command(1, t)];
            let start = Instant::now();
            w.step(&c);
            us.push(start.elapsed().as_secs_f64() * 1e6);
        }
        us.sort_by(f64::total_cmp);
        println!(
            "{run:>3}  {:>5}  {:>8.1}  {:>8.1}  {:>8.1}",
            us.len(),
            percentile(&us, 0.5),
            percentile(&us, 0.99),
            us[us.len() - 1]
        );
    }
}
