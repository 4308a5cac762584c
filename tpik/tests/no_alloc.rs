//! A fixed-size solve performs no heap allocation (a counting global allocator watches).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::{Const, SMatrix, SVector};
use tandem_tpik::{SolverParams, Stack};

struct Counting;

thread_local! {
    // Per thread: the harness allocates on its own threads meanwhile.
    static WATCHED: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    if WATCHED.with(Cell::get) {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn fixed_size_solve_does_not_allocate() {
    let mut stack = Stack::<Const<13>>::new(SolverParams::default());
    let j6 = SMatrix::<f64, 6, 13>::from_fn(|r, c| ((r * 13 + c) as f64 * 0.37).sin());
    let j1 = SMatrix::<f64, 1, 13>::from_fn(|_, c| (c as f64 * 0.11).cos());
    let a6 = SVector::<f64, 6>::from_element(0.7);
    let x6 = SVector::<f64, 6>::from_fn(|r, _| r as f64 * 0.1);
    WATCHED.with(|w| w.set(true));
    let before = ALLOCATIONS.with(Cell::get);
    let mut sum = 0.0;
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
    let after = ALLOCATIONS.with(Cell::get);
    WATCHED.with(|w| w.set(false));
    assert!(sum.is_finite());
    assert_eq!(
        after - before,
        0,
        "the fixed-size solve allocated {} times",
        after - before
    );
}
