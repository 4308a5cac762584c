//! Test support shared by the workspace's tests (a dev-dependency only).
//!
//! - [`CountingAlloc`]: a global allocator that counts the allocations of watched threads,
//!   for tests that a hot path does not allocate. Declare it once per test binary:
//!   `#[global_allocator] static ALLOC: CountingAlloc = CountingAlloc;`, then
//!   `assert_eq!(allocations_in(|| step()), 0)`.
//!   `TANDEM_TRACE_ALLOC=1` prints the backtrace of each counted allocation.
//! - [`config`]: the path of a shipped mission config.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::PathBuf;

/// The system allocator, counting the allocations of threads inside [`allocations_in`].
pub struct CountingAlloc;

thread_local! {
    // Per thread: the harness and other tests allocate on their own threads meanwhile.
    static WATCHED: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: a thread being torn down may allocate after its locals are gone.
    if WATCHED.try_with(Cell::get).unwrap_or(false) {
        let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
        trace();
    }
}

/// With `TANDEM_TRACE_ALLOC=1`, prints where a watched allocation came from (unwatched
/// meanwhile: the backtrace allocates itself).
fn trace() {
    WATCHED.with(|w| w.set(false));
    if std::env::var_os("TANDEM_TRACE_ALLOC").is_some() {
        eprintln!(
            "watched allocation at:\n{}",
            std::backtrace::Backtrace::force_capture()
        );
    }
    WATCHED.with(|w| w.set(true));
}

// SAFETY: every call is forwarded unchanged to `System`, which upholds GlobalAlloc's
// contract; counting touches only thread-local cells and never allocates.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's `layout` obligations are passed on as they are.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` through this allocator, with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as for dealloc; `new_size` is the caller's, passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` with the current thread watched; returns how many allocations it made. Only
/// meaningful in a test binary whose global allocator is [`CountingAlloc`].
pub fn allocations_in(f: impl FnOnce()) -> usize {
    WATCHED.with(|w| w.set(true));
    let before = ALLOCATIONS.with(Cell::get);
    f();
    let after = ALLOCATIONS.with(Cell::get);
    WATCHED.with(|w| w.set(false));
    after - before
}

/// The path of the shipped mission config `name` (`cooperative`, `uvms_nodule`, ...).
pub fn config(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs")).join(format!("{name}.toml"))
}
