//! One full iCAT solve of two representative hierarchies, fixed-size against the literal
//! dynamic-size SVD formulas, in the same run.
//!
//! `cargo bench --bench solve`

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Const, DMatrix, DVector, SMatrix, SVector};
use std::hint::black_box;
use tandem_robots::panda::{Panda, PandaFrame, PANDA_START_Q};
use tandem_robots::uvms::{Uvms, VehiclePose};
use tandem_robots::ROBUST_START_Q;
use tandem_tpik::naive::{self, Level};
use tandem_tpik::{SolverParams, Stack};

/// A level as fixed-size data: activation, Jacobian rows, reference.
struct Fixed<const R: usize, const N: usize>(SVector<f64, R>, SMatrix<f64, R, N>, SVector<f64, R>);

impl<const R: usize, const N: usize> Fixed<R, N> {
    fn level(&self) -> Level {
        Level {
            activation: DVector::from_column_slice(self.0.as_slice()),
            jacobian: DMatrix::from_column_slice(R, N, self.1.as_slice()),
            reference: DVector::from_column_slice(self.2.as_slice()),
        }
    }
}

fn panda_cooperative_first_pass(c: &mut Criterion) {
    let panda = Panda::default();
    let q = SVector::<f64, 7>::from(PANDA_START_Q);
    let (_, jt) = panda.jacobian(&q, PandaFrame::Tool);
    // Object Jacobian: tool twist moved to an object centre 3 cm along the tool x axis.
    let r = nalgebra::Vector3::new(0.03, 0.0, 0.0);
    let mut shift = SMatrix::<f64, 6, 6>::identity();
    shift
        .fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(-tandem_robots::frames::skew(&r)));
    let jo = shift * jt;
    // Every level partly active: the worst case (no level skipped).
    let jl = Fixed::<7, 7>(
        SVector::from([0.3, 0.0, 0.1, 0.8, 0.0, 0.2, 0.0]),
        SMatrix::identity(),
        SVector::from([0.1, 0.0, -0.05, 0.2, 0.0, 0.1, 0.0]),
    );
    let alt = Fixed::<1, 7>(
        SVector::from([0.4]),
        jt.fixed_rows::<1>(5).into(),
        SVector::from([0.05]),
    );
    let obj = Fixed::<6, 7>(
        SVector::repeat(1.0),
        jo,
        SVector::from([0.0, 0.1, 0.0, 0.2, -0.1, 0.1]),
    );

    let mut group = c.benchmark_group("panda_cooperative_first_pass");
    let mut stack = Stack::<Const<7>>::new(SolverParams::default());
    group.bench_function("fixed_eigen", |b| {
        b.iter(|| {
            stack.reset();
            stack.apply(black_box(&jl.0), black_box(&jl.1), black_box(&jl.2));
            stack.apply(black_box(&alt.0), black_box(&alt.1), black_box(&alt.2));
            stack.apply(black_box(&obj.0), black_box(&obj.1), black_box(&obj.2));
            stack.finish()
        })
    });
    // The common case while transporting: joint limits and altitude inactive (skipped).
    let idle = Fixed::<7, 7>(SVector::zeros(), SMatrix::identity(), SVector::zeros());
    let idle_alt = Fixed::<1, 7>(SVector::zeros(), alt.1, alt.2);
    group.bench_function("fixed_eigen_safety_inactive", |b| {
        b.iter(|| {
            stack.reset();
            stack.apply(black_box(&idle.0), black_box(&idle.1), black_box(&idle.2));
            stack.apply(
                black_box(&idle_alt.0),
                black_box(&idle_alt.1),
                black_box(&idle_alt.2),
            );
            stack.apply(black_box(&obj.0), black_box(&obj.1), black_box(&obj.2));
            stack.finish()
        })
    });
    let levels = [jl.level(), alt.level(), obj.level()];
    group.bench_function("naive_dynamic_svd", |b| {
        b.iter(|| naive::solve(7, black_box(&levels), &SolverParams::default()))
    });
    group.finish();
}

fn uvms_inspection(c: &mut Criterion) {
    let uvms = Uvms::default();
    let q = SVector::<f64, 7>::from(ROBUST_START_Q);
    let vehicle = VehiclePose::from_eta([10.5, 37.5, -38.0, 0.0, -0.06, 0.5]);
    let (_, jt) = uvms.tool_jacobian(&q, &vehicle);
    let mut jl_j = SMatrix::<f64, 7, 13>::zeros();
    jl_j.fixed_view_mut::<7, 7>(0, 0).fill_with_identity();
    let mut null_j = SMatrix::<f64, 6, 13>::zeros();
    null_j.fixed_view_mut::<6, 6>(0, 7).fill_with_identity();
    let row = |f: &dyn Fn(usize) -> f64| SMatrix::<f64, 1, 13>::from_fn(|_, c| f(c));
    // Eight tasks, each partly or fully active.
    let jl = Fixed::<7, 13>(
        SVector::from([0.0, 0.2, 0.0, 0.6, 0.0, 0.1, 0.0]),
        jl_j,
        SVector::repeat(0.05),
    );
    let manip = Fixed::<1, 13>(
        SVector::from([0.3]),
        row(&|c| {
            if c < 7 {
                0.1 * (c as f64 + 1.0).sin()
            } else {
                0.0
            }
        }),
        SVector::from([0.02]),
    );
    let min_alt = Fixed::<1, 13>(
        SVector::from([0.2]),
        row(&|c| if c == 9 { 1.0 } else { 0.0 }),
        SVector::from([0.1]),
    );
    let attitude = Fixed::<1, 13>(
        SVector::from([0.5]),
        row(&|c| if c == 10 { 1.0 } else { 0.0 }),
        SVector::from([-0.05]),
    );
    let altitude = Fixed::<1, 13>(
        SVector::from([0.7]),
        row(&|c| if c == 9 { 1.0 } else { 0.0 }),
        SVector::from([-0.1]),
    );
    let null = Fixed::<6, 13>(SVector::repeat(1.0), null_j, SVector::zeros());
    let pos = Fixed::<3, 13>(
        SVector::repeat(1.0),
        jt.fixed_rows::<3>(3).into(),
        SVector::from([0.1, -0.2, 0.05]),
    );
    let ori = Fixed::<3, 13>(
        SVector::repeat(1.0),
        jt.fixed_rows::<3>(0).into(),
        SVector::from([0.05, 0.0, -0.1]),
    );

    let mut group = c.benchmark_group("uvms_inspection_8_tasks");
    let mut stack = Stack::<Const<13>>::new(SolverParams::default());
    group.bench_function("fixed_eigen", |b| {
        b.iter(|| {
            stack.reset();
            stack.apply(black_box(&jl.0), &jl.1, &jl.2);
            stack.apply(black_box(&manip.0), &manip.1, &manip.2);
            stack.apply(black_box(&min_alt.0), &min_alt.1, &min_alt.2);
            stack.apply(black_box(&attitude.0), &attitude.1, &attitude.2);
            stack.apply(black_box(&null.0), &null.1, &null.2);
            stack.apply(black_box(&altitude.0), &altitude.1, &altitude.2);
            stack.apply(black_box(&pos.0), &pos.1, &pos.2);
            stack.apply(black_box(&ori.0), &ori.1, &ori.2);
            stack.finish()
        })
    });
    let levels = [
        jl.level(),
        manip.level(),
        min_alt.level(),
        attitude.level(),
        null.level(),
        altitude.level(),
        pos.level(),
        ori.level(),
    ];
    group.bench_function("naive_dynamic_svd", |b| {
        b.iter(|| naive::solve(13, black_box(&levels), &SolverParams::default()))
    });
    group.finish();
}

criterion_group!(benches, panda_cooperative_first_pass, uvms_inspection);
criterion_main!(benches);
