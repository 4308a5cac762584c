//! Whole missions in one process: the cost of a tick, every task and both passes included.
//!
//! `cargo bench --bench missions` (ticks/s = ticks per run / time per run).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use tandem::sim::Simulation;
use tandem_missions::Mission;

fn missions(c: &mut Criterion) {
    let mut group = c.benchmark_group("mission");
    group.sample_size(10);
    for name in [
        "cooperative",
        "cooperative_course",
        "bimanual",
        "uvms_nodule",
    ] {
        let path = format!("{}/configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let mission = Mission::load(&path, &[]).expect("shipped config");
        let ticks = Simulation::new(mission.clone())
            .unwrap()
            .run(|_| {})
            .unwrap()
            .ticks;
        group.throughput(Throughput::Elements(ticks));
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut sim = Simulation::new(mission.clone()).unwrap();
                sim.run(|_| {}).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, missions);
criterion_main!(benches);
