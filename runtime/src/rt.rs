//! Operating-system parts of a loop process: the stop signals (also the supervisor's death),
//! real-time setup, sleeping to an absolute deadline.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Arc;

pub use tandem_bus::now_ns;

/// The signal a child of `tandem launch` gets from the kernel when the supervisor dies
/// (`PR_SET_PDEATHSIG`): an ordered stop, as from the supervisor itself.
pub const PARENT_DIED: libc::c_int = libc::SIGTERM;

/// The same for a process that must outlast the others' stop (the logger, which records
/// the plant's last state first): SIGHUP, which [`linger_flag`] catches.
pub const PARENT_DIED_LINGER: libc::c_int = libc::SIGHUP;

/// Set when SIGINT or SIGTERM arrives; every loop polls it between waits.
pub fn stop_flag() -> std::io::Result<Arc<AtomicBool>> {
    flag_on(&[signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT])
}

/// Set when [`PARENT_DIED_LINGER`] arrives (instead of its default: the end of the
/// process). Register it first thing in `main` of a process that lingers.
pub fn linger_flag() -> std::io::Result<Arc<AtomicBool>> {
    flag_on(&[PARENT_DIED_LINGER])
}

/// A flag set by any of `signals`, each of which first sends our output to /dev/null if
/// our parent is gone (see [`detach_if_orphaned`]).
fn flag_on(signals: &[libc::c_int]) -> std::io::Result<Arc<AtomicBool>> {
    // The parent we started with: the supervisor, whose pipes read our output.
    PARENT.store(
        std::os::unix::process::parent_id() as i32,
        Ordering::Relaxed,
    );
    let flag = Arc::new(AtomicBool::new(false));
    for &s in signals {
        // Registered first, so that it has run before the flag is seen.
        // SAFETY: the action only calls getppid, open, dup2 and close, all async-signal-safe,
        // and touches no lock or allocation.
        unsafe { signal_hook::low_level::register(s, detach_if_orphaned)? };
        signal_hook::flag::register(s, Arc::clone(&flag))?;
    }
    Ok(flag)
}

/// The parent process recorded by the first flag registration.
static PARENT: AtomicI32 = AtomicI32::new(0);

/// When the process that read our stdout and stderr (the supervisor, through pipes) is
/// gone, writing to them fails with EPIPE and `eprintln!` would panic in the middle of the
/// ordered stop: point both at /dev/null instead. Async-signal-safe.
fn detach_if_orphaned() {
    // SAFETY: getppid has no preconditions.
    if unsafe { libc::getppid() } == PARENT.load(Ordering::Relaxed) {
        return;
    }
    // SAFETY: a constant NUL-terminated path; dup2 and close act on descriptors only.
    unsafe {
        let fd = libc::open(c"/dev/null".as_ptr(), libc::O_WRONLY);
        if fd >= 0 {
            libc::dup2(fd, libc::STDOUT_FILENO);
            libc::dup2(fd, libc::STDERR_FILENO);
            libc::close(fd);
        }
    }
}

/// Whether the flag is set.
pub fn stopping(flag: &AtomicBool) -> bool {
    flag.load(Ordering::Relaxed)
}

/// Real-time setup of a loop process: lock memory (a locked page is never paged out) and
/// take a SCHED_FIFO priority. Returns a warning for each step that was not permitted.
///
/// Pages are locked as they are first touched (`MCL_ONFAULT`), not all at once: the pools
/// of the run's services are sized for 16 robots and every observer, and most of their
/// pages are never touched by a given process; locking them all made each real-time
/// process hold them all (docs/BENCHMARKS.md, "Scale-out"). A page's first touch costs one
/// minor fault, once.
pub fn realtime_setup(priority: i32) -> Vec<String> {
    let mut warnings = Vec::new();
    let flags = libc::MCL_CURRENT | libc::MCL_FUTURE | libc::MCL_ONFAULT;
    // SAFETY: mlockall takes flags only and acts on this process.
    if unsafe { libc::mlockall(flags) } != 0 {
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

/// Sets the nice value of the calling thread (on Linux nice is per thread) and so of the
/// threads it starts from now on. Returns a warning if that was not permitted.
pub fn nice(value: i32) -> Option<String> {
    // SAFETY: setpriority takes plain integers; who 0 is the calling thread on Linux.
    if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, value) } != 0 {
        return Some(format!(
            "nice {value} not permitted ({}): running at the default",
            std::io::Error::last_os_error()
        ));
    }
    None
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
