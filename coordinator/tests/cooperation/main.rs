//! The coordinator's integration tests, one binary (its allocator counts per thread).

use tandem_testkit::CountingAlloc;

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

mod cooperation;
mod no_alloc;
mod oracle;
