//! What every process of a run shares: its command-line arguments and its stop signal.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::bus::Run;

/// How the plant advances time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum Mode {
    /// Step as soon as every command of the tick is in: deterministic, as fast as possible.
    #[default]
    Lockstep,
    /// Step on absolute deadlines at the mission's rate, applying the newest commands.
    Realtime,
}

/// Arguments every process of a run takes (the supervisor passes them).
#[derive(Clone, Debug, clap::Args)]
pub struct RunArgs {
    /// Mission config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Config overrides, as for `tandem sim`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// The run's iceoryx2 prefix.
    #[arg(long)]
    pub run: String,
    /// The run's iceoryx2 root directory.
    #[arg(long)]
    pub run_root: PathBuf,
    /// Timing mode.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
}

impl RunArgs {
    /// The run these arguments name.
    pub fn run(&self) -> Run {
        Run::new(self.run.clone(), self.run_root.clone())
    }
}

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
    // SAFETY: plain syscalls on this process.
    unsafe {
        if libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) != 0 {
            warnings.push(format!(
                "mlockall not permitted ({}): page faults may delay ticks",
                std::io::Error::last_os_error()
            ));
        }
        let param = libc::sched_param {
            sched_priority: priority,
        };
        if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
            warnings.push(format!(
                "SCHED_FIFO not permitted ({}): running with normal priority",
                std::io::Error::last_os_error()
            ));
        }
    }
    warnings
}

/// The plant's latest state if a run is in progress (this process is a restart): a phase
/// owner resumes from the phase in it (`state.phase`, for tick `state.header.tick`).
pub fn running_state(
    states: &crate::bus::Inbox<crate::PlantState>,
    wake: &crate::bus::Wake,
) -> Result<Option<crate::PlantState>, crate::bus::BusError> {
    // The plant's last state arrives as history within one of its idle refreshes.
    for _ in 0..4 {
        if let Some(s) = states.latest()? {
            return Ok((s.header.tick > 0).then_some(s));
        }
        wake.wait(std::time::Duration::from_millis(25))?;
    }
    Ok(None)
}

/// The phase to resume from, out of [`running_state`].
pub fn resume_phase_of(state: &crate::PlantState) -> crate::MissionPhase {
    let mut p = state.phase;
    p.header.tick = state.header.tick;
    p
}

/// How often a process proves it is alive when it has nothing else to say.
pub const HEARTBEAT_INTERVAL: std::time::Duration = std::time::Duration::from_millis(100);

/// A process's heartbeat: an event at most every [`HEARTBEAT_INTERVAL`], sent from its
/// loops (also while it waits), so that the supervisor can tell a hang from a wait.
pub struct Heartbeat {
    event: crate::ProcessEvent,
    last: std::time::Instant,
}

impl Heartbeat {
    pub fn new(process: &str) -> Self {
        Self {
            event: crate::ProcessEvent::new(crate::EventKind::Heartbeat, process, ""),
            last: std::time::Instant::now(),
        }
    }

    /// Sends the heartbeat if it is due. No allocation.
    pub fn beat(
        &mut self,
        events: &mut crate::bus::Outbox<crate::ProcessEvent>,
    ) -> Result<(), crate::bus::BusError> {
        if self.last.elapsed() >= HEARTBEAT_INTERVAL {
            self.last = std::time::Instant::now();
            events.send(self.event)?;
        }
        Ok(())
    }
}
