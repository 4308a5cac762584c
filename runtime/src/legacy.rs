//! Helpers of the hand-written process loops, until every process runs on [`crate::run`].

use std::time::{Duration, Instant};

use tandem_bus::{BusError, Inbox, Outbox, Wake};
use tandem_messages::protocol::HEARTBEAT_INTERVAL;
use tandem_messages::{EventKind, MissionPhase, PlantState, ProcessEvent, Role};

/// The plant's latest state if a run is in progress (this process is a restart).
pub fn running_state(
    states: &Inbox<PlantState>,
    wake: &Wake,
) -> Result<Option<PlantState>, BusError> {
    for _ in 0..4 {
        if let Some(s) = states.latest()? {
            return Ok((s.header.tick > 0).then_some(s));
        }
        wake.wait(Duration::from_millis(25))?;
    }
    Ok(None)
}

/// The phase to resume from: the one the plant followed, at the state's tick.
pub fn resume_phase_of(state: &PlantState) -> MissionPhase {
    let mut p = state.phase;
    p.header.tick = state.header.tick;
    p
}

/// A process's heartbeat: an event at most every [`HEARTBEAT_INTERVAL`].
pub struct Heartbeat {
    event: ProcessEvent,
    last: Instant,
}

impl Heartbeat {
    /// The heartbeat of `role`.
    pub fn new(role: &Role) -> Self {
        Self {
            event: ProcessEvent::new(EventKind::Heartbeat, &role.to_string(), ""),
            last: Instant::now(),
        }
    }

    /// Sends the heartbeat if it is due. No allocation.
    pub fn beat(&mut self, events: &mut Outbox<ProcessEvent>) -> Result<(), BusError> {
        if self.last.elapsed() >= HEARTBEAT_INTERVAL {
            self.last = Instant::now();
            events.send(self.event)?;
        }
        Ok(())
    }
}
