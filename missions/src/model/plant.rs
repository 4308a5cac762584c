//! `[plant]`: which engine steps the world, and what only a physics engine needs.

use crate::model::Engine;

/// The plant's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantSettings {
    /// The engine.
    pub engine: Engine,
    /// Mass of the carried object (kg): MuJoCo only (the kinematic plant has no masses).
    pub object_mass_kg: f64,
}

impl Default for PlantSettings {
    /// The kinematic plant; a 0.5 kg object.
    fn default() -> Self {
        Self {
            engine: Engine::Kinematic,
            object_mass_kg: 0.5,
        }
    }
}
