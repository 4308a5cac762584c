//! The solver's integration tests, one binary (its allocator counts per thread, so the
//! no-allocation test runs beside the others).

use tandem_testkit::CountingAlloc;

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

mod no_alloc;
mod priority;
mod reference;
