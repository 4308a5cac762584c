//! The one interface of the plant's engines: the kinematic [`Plant`] and, with the
//! `mujoco` feature, the MuJoCo world. The plant process steps a `Box<dyn World>` and
//! never knows which engine it is.

use tandem_messages::protocol::STAGES;
use tandem_messages::{Command, MissionPhase, PlantState, MAX_ROBOTS};
use tandem_missions::Engine;

use crate::{Fault, Plant};

/// An engine that steps the mission's world.
pub trait World: std::fmt::Debug + Send {
    /// The state of the current tick (a complete checkpoint of the world).
    fn state(&self) -> &PlantState;
    /// The faults of the last step.
    fn faults(&self) -> &[Fault];
    /// Follows the mission phase (the grasp happens here).
    fn follow(&mut self, phase: &MissionPhase);
    /// One tick: `commands[i]` robot `i`'s command, or None to hold it.
    fn step(&mut self, commands: &[Option<Command>]);
    /// One more step with every robot held, no faults (the end of a run).
    fn rest(&mut self);
    /// Continues from `state`, a dead plant's last (its checkpoint).
    fn restore(&mut self, state: &PlantState) -> Result<(), WorldError>;
    /// Real time: the timing of the last step, into the state.
    fn stamp_timing(
        &mut self,
        lateness_us: f64,
        command_latency_us: [f64; MAX_ROBOTS],
        stage_us: [[f64; STAGES]; MAX_ROBOTS],
    );
}

/// An engine that could not be built or restored.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// MuJoCo did not accept the model assembled from the mission.
    #[error("MuJoCo model of mission `{mission}`: {message}")]
    Model { mission: String, message: String },
    /// A vendored model file is missing or malformed.
    #[error("robot model {path}: {message}")]
    Robot { path: String, message: String },
    /// The checkpoint does not fit this world (another mission's, or damaged).
    #[error("checkpoint at tick {tick}: {message}")]
    Checkpoint { tick: u64, message: String },
    /// The mission asks for an engine this build does not have.
    #[error("this build has no {0:?} engine (build with --features mujoco)")]
    NotBuilt(Engine),
}

impl World for Plant {
    fn state(&self) -> &PlantState {
        Plant::state(self)
    }

    fn faults(&self) -> &[Fault] {
        Plant::faults(self)
    }

    fn follow(&mut self, phase: &MissionPhase) {
        Plant::follow(self, phase);
    }

    fn step(&mut self, commands: &[Option<Command>]) {
        Plant::step(self, commands);
    }

    fn rest(&mut self) {
        Plant::rest(self);
    }

    fn restore(&mut self, state: &PlantState) -> Result<(), WorldError> {
        Plant::restore(self, state);
        Ok(())
    }

    fn stamp_timing(
        &mut self,
        lateness_us: f64,
        command_latency_us: [f64; MAX_ROBOTS],
        stage_us: [[f64; STAGES]; MAX_ROBOTS],
    ) {
        Plant::stamp_timing(self, lateness_us, command_latency_us, stage_us);
    }
}
