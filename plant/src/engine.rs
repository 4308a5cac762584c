//! Which engine a mission's world is built on (apart from the interface, so that the
//! engines and the interface do not import each other in a circle).

use tandem_missions::{Engine, Mission};

use crate::world::{World, WorldError};
use crate::Plant;

/// The world of `mission`, on its `[plant] engine`.
pub fn build(mission: &Mission) -> Result<Box<dyn World>, WorldError> {
    match mission.plant.engine {
        Engine::Kinematic => Ok(Box::new(Plant::new(mission))),
        #[cfg(feature = "mujoco")]
        Engine::Mujoco => Ok(Box::new(crate::mujoco::MujocoWorld::new(mission)?)),
        #[cfg(not(feature = "mujoco"))]
        // The mission compiler refuses it first (a spanned config error).
        Engine::Mujoco => Err(WorldError::NotBuilt(Engine::Mujoco)),
    }
}
