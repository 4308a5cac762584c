//! Mission phases: which action runs, when it ends, and the transition factors it implies.

use tandem_messages::{MissionPhase, PlantState};
use tandem_tpik::ActionTransition;

use crate::model::{Condition, Mission};
use crate::tasks::Outcome;

/// Owns the mission phase: switches actions when their condition holds.
///
/// The phase used at tick `k` depends only on outcomes up to tick `k - 1`, so every
/// process that sees the same outcomes computes the same phases.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequencer {
    phase: MissionPhase,
    dt: f64,
    conditions: Vec<Condition>,
    grasp: Vec<bool>,
}

impl Sequencer {
    /// At mission start: the first action, as if it had always run (no fade-in).
    pub fn new(mission: &Mission) -> Self {
        let phase = MissionPhase {
            grasped: u8::from(mission.actions[0].grasp),
            ..MissionPhase::default()
        };
        Self::resume(mission, phase)
    }

    /// Continues from a known phase (a restarted owner).
    pub fn resume(mission: &Mission, phase: MissionPhase) -> Self {
        Self {
            phase,
            dt: mission.dt,
            conditions: mission.actions.iter().map(|a| a.until.clone()).collect(),
            grasp: mission.actions.iter().map(|a| a.grasp).collect(),
        }
    }

    /// The current phase.
    pub fn phase(&self) -> &MissionPhase {
        &self.phase
    }

    /// Whether the last action's condition has held.
    pub fn completed(&self) -> bool {
        self.phase.completed != 0
    }

    /// Looks at tick `tick`'s outcomes (indexed by unified task) and decides the phase of
    /// tick `tick + 1`. Returns true when the action changed.
    pub fn observe(&mut self, tick: u64, outcomes: &[Outcome]) -> bool {
        if self.completed() {
            return false;
        }
        let action = self.phase.action as usize;
        let c = &self.conditions[action];
        let elapsed = (tick + 1 - self.phase.switch_tick) as f64 * self.dt;
        let holds = elapsed >= c.after_s - 1e-9
            && c.reached.iter().all(|&t| outcomes[t].reached)
            && c.engaged
                .iter()
                .all(|&t| outcomes[t].activation > c.engaged_above);
        if !holds {
            return false;
        }
        if action + 1 == self.conditions.len() {
            self.phase.completed = 1;
            return false;
        }
        self.phase.previous = self.phase.action;
        self.phase.action += 1;
        self.phase.switch_tick = tick + 1;
        self.phase.action_start_ticks[action + 1] = tick + 1;
        if self.grasp[action + 1] {
            self.phase.grasped = 1;
        }
        true
    }
}

/// The phase the plant followed in `state`, stamped with the state's tick: where a
/// restarted phase owner resumes, and what a controller follows until the owner's arrives.
pub fn phase_of_state(state: &PlantState) -> MissionPhase {
    let mut p = state.phase;
    p.header.tick = state.header.tick;
    p
}

/// The transition state of `phase` at tick `tick`.
pub fn transition(mission: &Mission, phase: &MissionPhase, tick: u64) -> ActionTransition {
    let current = &mission.actions[phase.action as usize];
    let previous = &mission.actions[phase.previous as usize];
    ActionTransition {
        previous: previous.tasks,
        current: current.tasks,
        since_switch: tick.saturating_sub(phase.switch_tick) as f64 * mission.dt,
        duration: mission.transition_s,
        shape: current.transition,
    }
}
