//! Cost of one coordination cycle.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Isometry3, SMatrix};
use std::hint::black_box;
use tandem_coordinator::{
    cooperate, cooperate_pair, object_projector, ArmRequest, CoordinatorParams, Twist,
};

fn request(k: usize) -> ArmRequest {
    let j =
        SMatrix::<f64, 6, 7>::from_fn(|r, c| (((r * 7 + c + 13 * k) as f64).powi(2) * 0.37).sin());
    ArmRequest {
        xdot_nc: Twist::from_fn(|r, _| (r + k) as f64 * 0.1),
        xref: Twist::from_fn(|r, _| (r * k) as f64 * 0.05),
        h: object_projector(&j),
        implied_object: Isometry3::translation(0.001 * k as f64, 0.0, 0.0),
    }
}

fn bench(c: &mut Criterion) {
    let params = CoordinatorParams {
        stress_gain: 1.0,
        ..CoordinatorParams::default()
    };
    let (a, b) = (request(1), request(2));
    c.bench_function("cooperate_pair", |bench| {
        bench.iter(|| cooperate_pair(black_box(&params), black_box(&a), black_box(&b)))
    });
    let j = SMatrix::<f64, 6, 7>::from_fn(|r, c| (((r + 2 * c) as f64).powi(2) * 0.21).cos());
    c.bench_function("object_projector", |bench| {
        bench.iter(|| object_projector(black_box(&j)))
    });
    for n in [3, 8, 16] {
        let arms: Vec<ArmRequest> = (1..=n).map(request).collect();
        let mut w = vec![0.0; n];
        let mut xt = vec![Twist::zeros(); n];
        c.bench_function(&format!("cooperate_{n}_arms"), |bench| {
            bench.iter(|| cooperate(black_box(&params), black_box(&arms), &mut w, &mut xt))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
