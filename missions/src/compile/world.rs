//! `[world]`, `[[robots]]` and `[goals]`: what the tasks refer to.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, SVector, Translation3, UnitQuaternion, Vector3};
use tandem_robots::frames::rpy_rotation;
use tandem_robots::panda::{Panda, PANDA_START_Q};
use tandem_robots::uvms::{Uvms, VehiclePose};
use tandem_robots::ROBUST_START_Q;
use toml::Spanned;

use crate::compile::numbers::{
    finite, finite_or, finite_positive, pose, start_pose, vehicle_start,
};
use crate::compile::raw::{RawPose, RawRobot, RawWorld};
use crate::error::{ConfigError, Source};
use crate::model::{ModelName, ObjectSpec, Robot, RobotModel, World};

/// `[world]`: heights, the nodule and the carried object.
pub(super) fn compile_world(w: &RawWorld, src: Source) -> Result<World, ConfigError> {
    let object = match &w.object {
        Some(o) => {
            let o = o.get_ref();
            let centre = finite(src, &o.centre, "world.object.centre")?;
            let rpy = match &o.rpy {
                Some(r) => finite(src, r, "world.object.rpy")?,
                None => [0.0; 3],
            };
            Some(ObjectSpec {
                pose: Isometry3::from_parts(
                    Translation3::from(Vector3::from(centre)),
                    UnitQuaternion::from_rotation_matrix(&rpy_rotation(&Vector3::from(rpy))),
                ),
                length: finite_positive(src, &o.length, "world.object.length")?,
            })
        }
        None => None,
    };
    Ok(World {
        table_z: finite_or(src, &w.table_z, "world.table_z", 0.0)?,
        seabed_z: finite_or(src, &w.seabed_z, "world.seabed_z", 0.0)?,
        nodule: match &w.nodule {
            Some(n) => Some(Vector3::from(finite(src, n, "world.nodule")?)),
            None => None,
        },
        object,
    })
}

/// `[[robots]]`: at least one, names unique, at most `MAX_ROBOTS`.
pub(super) fn compile_robots(
    raw: &[Spanned<RawRobot>],
    src: Source,
) -> Result<Vec<Robot>, ConfigError> {
    if raw.is_empty() {
        return Err(src.error(0..0, "robots", "a mission needs at least one robot"));
    }
    let mut robots: Vec<Robot> = Vec::new();
    for r in raw {
        let name = r.get_ref().name.get_ref();
        if robots.iter().any(|x| &x.name == name) {
            return Err(src.error(
                r.get_ref().name.span(),
                format!("robots.{name}"),
                format!("robot name `{name}` is used twice"),
            ));
        }
        robots.push(compile_robot(r, src)?);
    }
    if let Some(extra) = raw.get(tandem_messages::MAX_ROBOTS) {
        return Err(src.error(
            extra.span(),
            "robots",
            format!("at most {} robots", tandem_messages::MAX_ROBOTS),
        ));
    }
    Ok(robots)
}

/// One robot: its model (a Panda with base and tool, or a UVMS with its vehicle start
/// pose) and its start joint positions (the model's default unless given).
fn compile_robot(r: &Spanned<RawRobot>, src: Source) -> Result<Robot, ConfigError> {
    let span = r.span();
    let r = r.get_ref();
    let name = r.name.get_ref().clone();
    let key = format!("robots.{name}");
    let base = match &r.base {
        Some(b) => pose(src, b.get_ref(), &format!("{key}.base"))?,
        None => Isometry3::identity(),
    };
    let (model, q0, vehicle0) = match r.model.get_ref() {
        ModelName::Panda => {
            if let Some(v) = &r.vehicle0 {
                return Err(src.error(
                    v.span(),
                    format!("{key}.vehicle0"),
                    "a panda has no vehicle",
                ));
            }
            let mut panda = Panda::default().with_base(base);
            if let Some(t) = &r.tool {
                panda = panda.with_tool(pose(src, t.get_ref(), &format!("{key}.tool"))?);
            }
            (RobotModel::Panda(panda), PANDA_START_Q, None)
        }
        ModelName::Uvms => {
            if let Some(t) = r.tool.as_ref().or(r.base.as_ref()) {
                return Err(src.error(
                    t.span(),
                    &key,
                    "a uvms has a fixed tool and no base: remove `tool`/`base`",
                ));
            }
            let vehicle = match &r.vehicle0 {
                Some(v) => vehicle_start(src, v, &format!("{key}.vehicle0"))?,
                None => {
                    return Err(src.error(
                        span,
                        &key,
                        "a uvms needs `vehicle0 = [x, y, z, roll, pitch, yaw]`",
                    ))
                }
            };
            (
                RobotModel::Uvms(Uvms::default()),
                ROBUST_START_Q,
                Some(VehiclePose::from_eta(vehicle)),
            )
        }
    };
    let q0 = match &r.q0 {
        Some(q) => start_pose(src, q, &model, &format!("{key}.q0"))?,
        None => q0,
    };
    Ok(Robot {
        name,
        model,
        q0: SVector::from(q0),
        vehicle0,
    })
}

/// `[goals]`: named poses the tasks refer to.
pub(super) fn compile_goals(
    raw: &BTreeMap<String, Spanned<RawPose>>,
    src: Source,
) -> Result<BTreeMap<String, Isometry3<f64>>, ConfigError> {
    let mut goals = BTreeMap::new();
    for (name, g) in raw {
        goals.insert(
            name.clone(),
            pose(src, g.get_ref(), &format!("goals.{name}"))?,
        );
    }
    Ok(goals)
}
