//! `[plant]`: the engine, and the object's mass for a physics engine. MuJoCo is an
//! optional part of the build: asking for it in a build without it is a config error at
//! the engine's line, not a failure at the first step.

use toml::Spanned;

use crate::compile::raw::RawPlant;
use crate::error::{ConfigError, Source};
use crate::model::{Engine, PlantSettings, Robot, RobotModel, World};

/// The heaviest object a pair of Pandas could lift (3 kg payload each), with room.
const MAX_OBJECT_KG: f64 = 100.0;

/// Whether this build has the MuJoCo engine (`tandem-plant`'s `mujoco` feature turns on
/// this crate's).
pub const MUJOCO_BUILT: bool = cfg!(feature = "mujoco");

pub(super) fn compile_plant(
    p: &RawPlant,
    robots: &[Robot],
    world: &World,
    src: Source,
) -> Result<PlantSettings, ConfigError> {
    let d = PlantSettings::default();
    let engine = p.engine.as_ref().map_or(d.engine, |e| *e.get_ref());
    if engine == Engine::Mujoco {
        check_mujoco(p.engine.as_ref(), robots, world, src)?;
    }
    let object_mass_kg = match &p.object_mass_kg {
        None => d.object_mass_kg,
        Some(m)
            if m.get_ref().is_finite()
                && (0.0..=MAX_OBJECT_KG).contains(m.get_ref())
                && *m.get_ref() > 0.0 =>
        {
            *m.get_ref()
        }
        Some(m) => {
            return Err(src.error(
                m.span(),
                "plant.object_mass_kg",
                format!(
                    "expected a mass > 0 and at most {MAX_OBJECT_KG} kg, found {}",
                    m.get_ref()
                ),
            ))
        }
    };
    Ok(PlantSettings {
        engine,
        object_mass_kg,
    })
}

/// MuJoCo: built in, and a world it models (Pandas on a table).
fn check_mujoco(
    engine: Option<&Spanned<Engine>>,
    robots: &[Robot],
    world: &World,
    src: Source,
) -> Result<(), ConfigError> {
    let span = engine.map_or(0..0, |e| e.span());
    if !MUJOCO_BUILT {
        return Err(src.error(
            span,
            "plant.engine",
            "expected \"kinematic\": this build has no MuJoCo engine (run tools/mujoco/fetch.sh, then build with --features mujoco)",
        ));
    }
    if let Some(r) = robots
        .iter()
        .find(|r| !matches!(r.model, RobotModel::Panda(_)))
    {
        return Err(src.error(
            span,
            "plant.engine",
            format!("expected Pandas only: the MuJoCo world models Pandas on a table, robot `{}` is not a panda", r.name),
        ));
    }
    if world.nodule.is_some() {
        return Err(src.error(
            span,
            "plant.engine",
            "expected a table world: MuJoCo has no seabed",
        ));
    }
    Ok(())
}
