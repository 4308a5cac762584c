//! Test support shared by the workspace's tests (a dev-dependency only).
//!
//! - [`CountingAlloc`]: a global allocator that counts the allocations of watched threads,
//!   for tests that a hot path does not allocate. Declare it once per test binary:
//!   `#[global_allocator] static ALLOC: CountingAlloc = CountingAlloc;`, then
//!   `assert_eq!(allocations_in(|| step()), 0)`.
//!   `TANDEM_TRACE_ALLOC=1` prints the backtrace of each counted allocation.
//! - [`config`]: the path of a shipped mission config; [`mission`]: that config loaded.
//! - Message fixtures, every other field its default: [`state`], [`command`], [`phase`],
//!   [`request`], [`status`]; [`WithHeader`] sets the rest of a fixture's header
//!   (`command(0, 5, 0.5).with_epoch(1)`), struct update syntax any other field
//!   (`Command { hold: 1, ..command(0, 5, 0.0) }`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::PathBuf;

use tandem_messages::{
    Command, ControllerStatus, CoopRequest, MissionPhase, Payload, PlantState, ARM_JOINTS,
};
use tandem_missions::Mission;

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

/// The shipped mission config `name` loaded, no overrides; panics naming it if it fails.
pub fn mission(name: &str) -> Mission {
    Mission::load(config(name), &[]).unwrap_or_else(|e| panic!("config {name}: {e}"))
}

/// A default plant state stamped `tick`.
pub fn state(tick: u64) -> PlantState {
    let mut s = PlantState::default();
    s.header.tick = tick;
    s
}

/// A command of `robot` computed from the state of `tick`: every joint velocity `v`
/// (rad/s), no vehicle velocity, not a hold.
pub fn command(robot: u32, tick: u64, v: f64) -> Command {
    let mut c = Command {
        robot,
        qdot: [v; ARM_JOINTS],
        ..Command::default()
    };
    c.header.tick = tick;
    c
}

/// The default mission phase (the first action, from tick 0) stamped `tick`.
pub fn phase(tick: u64) -> MissionPhase {
    let mut p = MissionPhase::default();
    p.header.tick = tick;
    p
}

/// A cooperation request of `robot` at `tick`, all zero.
pub fn request(robot: u32, tick: u64) -> CoopRequest {
    let mut r = CoopRequest {
        robot,
        ..CoopRequest::default()
    };
    r.header.tick = tick;
    r
}

/// A status of `controller` at `tick`, reporting no task.
pub fn status(controller: u32, tick: u64) -> ControllerStatus {
    let mut s = ControllerStatus {
        controller,
        ..ControllerStatus::default()
    };
    s.header.tick = tick;
    s
}

/// Sets the rest of a payload's [`tandem_messages::Header`] on a fixture, by value.
pub trait WithHeader: Sized {
    /// With sender epoch `epoch`.
    fn with_epoch(self, epoch: u64) -> Self;
    /// With sender sequence number `seq`.
    fn with_seq(self, seq: u64) -> Self;
    /// With send stamp `stamp_ns` (monotonic ns).
    fn with_stamp_ns(self, stamp_ns: u64) -> Self;
}

impl<P: Payload> WithHeader for P {
    fn with_epoch(mut self, epoch: u64) -> Self {
        self.header_mut().epoch = epoch;
        self
    }

    fn with_seq(mut self, seq: u64) -> Self {
        self.header_mut().seq = seq;
        self
    }

    fn with_stamp_ns(mut self, stamp_ns: u64) -> Self {
        self.header_mut().stamp_ns = stamp_ns;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixtures_set_only_what_they_name() {
        let c = command(1, 5, 0.5)
            .with_epoch(2)
            .with_seq(3)
            .with_stamp_ns(4);
        let mut expected = Command {
            robot: 1,
            qdot: [0.5; ARM_JOINTS],
            ..Command::default()
        };
        expected.header = tandem_messages::Header {
            tick: 5,
            seq: 3,
            epoch: 2,
            stamp_ns: 4,
        };
        assert_eq!(c, expected);
        let mut p = MissionPhase::default();
        p.header.tick = 7;
        assert_eq!(phase(7), p);
        assert_eq!(state(9).header.tick, 9);
        assert_eq!(state(9).robots, PlantState::default().robots);
        assert_eq!((request(1, 2).robot, request(1, 2).header.tick), (1, 2));
        assert_eq!((status(1, 2).controller, status(1, 2).task_count), (1, 0));
    }

    #[test]
    fn a_shipped_mission_loads() {
        assert!(!mission("cooperative").robots.is_empty());
    }
}
