//! Pose + Jacobian timings of the Panda tool and the UVMS tool.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::SVector;
use tandem_robots::panda::{Panda, PandaFrame, PANDA_START_Q};
use tandem_robots::robust::ROBUST_START_Q;
use tandem_robots::uvms::{Uvms, VehiclePose};

fn kinematics(c: &mut Criterion) {
    let panda = Panda::default();
    let q = SVector::<f64, 7>::from(PANDA_START_Q);
    c.bench_function("panda_tool_jacobian", |b| {
        b.iter(|| black_box(&panda).jacobian(black_box(&q), black_box(PandaFrame::Tool)))
    });

    let uvms = Uvms::default();
    let q = SVector::<f64, 7>::from(ROBUST_START_Q);
    let vehicle = VehiclePose::from_eta([8.5, 38.5, -36.0, 0.0, -0.06, 0.5]);
    c.bench_function("uvms_tool_jacobian", |b| {
        b.iter(|| black_box(&uvms).tool_jacobian(black_box(&q), black_box(&vehicle)))
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
