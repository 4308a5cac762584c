//! Operating-system parts of a loop process: the stop signal, real-time setup, sleeping to
//! an absolute deadline.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

pub use tandem_bus::now_ns;

/// Set when SIGINT or SIGTERM arrives; every loop polls it between waits.
pub fn stop_flag() -> std::io::Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&flag))?;
    signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&flag))?;
    Ok(flag)
}

/// Whether the flag is set.
pub fn stopping(flag: &AtomicBool) -> bool {
    flag.load(Ordering::Relaxed)
}

/// Real-time setup of a loop process: lock memory (no page faults in the loop) and take a
/// SCHED_FIFO priority. Returns a warning for each step that was not permitted.
pub fn realtime_setup(priority: i32) -> Vec<String> {
    let mut warnings = Vec::new();
    // SAFETY: mlockall takes flags only and acts on this process.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        warnings.push(format!(
            "mlockall not permitted ({}): page faults may delay ticks",
            std::io::Error::last_os_error()
        ));
    }
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` outlives the call, which only reads it; pid 0 is this process.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        warnings.push(format!(
            "SCHED_FIFO not permitted ({}): running with normal priority",
            std::io::Error::last_os_error()
        ));
    }
    warnings
}

/// Sleeps until the monotonic clock reaches `deadline_ns` (an hrtimer: a socket wait's
/// timeout is rounded to scheduler ticks, far too coarse at 1 kHz).
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: clock_nanosleep reads `ts`, which outlives the call; a null remainder is
    // allowed with TIMER_ABSTIME.
    while unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    } == libc::EINTR
    {}
}
