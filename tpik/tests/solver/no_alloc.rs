//! A fixed-size solve performs no heap allocation (the binary's counting allocator watches).

use tandem_testkit::allocations_in;

use nalgebra::{Const, SMatrix, SVector};
use tandem_tpik::{SolverParams, Stack};

#[test]
fn fixed_size_solve_does_not_allocate() {
    let mut stack = Stack::<Const<13>>::new(SolverParams::default());
    let j6 = SMatrix::<f64, 6, 13>::from_fn(|r, c| ((r * 13 + c) as f64 * 0.37).sin());
    let j1 = SMatrix::<f64, 1, 13>::from_fn(|_, c| (c as f64 * 0.11).cos());
    let a6 = SVector::<f64, 6>::from_element(0.7);
    let x6 = SVector::<f64, 6>::from_fn(|r, _| r as f64 * 0.1);
    let mut sum = 0.0;
    let allocations = allocations_in(|| {
        for k in 0..100 {
            stack.reset();
            stack.apply(
                &SVector::<f64, 1>::new(0.3),
                &j1,
                &SVector::<f64, 1>::new(k as f64 * 1e-3),
            );
            stack.apply(&a6, &j6, &x6);
            sum += stack.finish().sum();
        }
    });
    assert!(sum.is_finite());
    assert_eq!(
        allocations, 0,
        "the fixed-size solve allocated {allocations} times"
    );
}
