//! The plant's integration tests, one binary (its allocator counts per thread).

use tandem_testkit::CountingAlloc;

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[cfg(feature = "mujoco")]
mod mujoco;
mod no_alloc;
mod plant;
