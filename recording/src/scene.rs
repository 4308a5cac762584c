//! The still parts of a run's 3D view as one `foxglove.SceneUpdate`: the table, the object,
//! the seabed and the nodule, and every robot drawn as one line per link. Each entity is
//! locked to its frame of `/tf` (a link, the object, the vehicle), so the update is sent
//! once and the drawing follows the frames: a recording and a live view draw the arms with
//! no layout and no model file.

use nalgebra::{Isometry3, Vector3};
use serde_json::{json, Value};
use tandem_messages::RobotState;
use tandem_missions::{Mission, RobotModel};

use crate::foxglove::{Frames, RobotFrames, OBJECT};

/// JSON Schema of `foxglove.SceneUpdate`, the fields the scene uses (the 3D panel reads
/// `/scene` by its name).
pub const SCENE_UPDATE_SCHEMA: &str = r##"{
  "title": "foxglove.SceneUpdate",
  "type": "object",
  "properties": {
    "deletions": {"type": "array", "items": {"type": "object"}},
    "entities": {"type": "array", "items": {
      "title": "foxglove.SceneEntity",
      "type": "object",
      "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_locked": {"type": "boolean"},
        "metadata": {"type": "array", "items": {"type": "object"}},
        "arrows": {"type": "array", "items": {"type": "object"}},
        "cubes": {"type": "array", "items": {"title": "foxglove.CubePrimitive", "type": "object"}},
        "spheres": {"type": "array", "items": {"title": "foxglove.SpherePrimitive", "type": "object"}},
        "cylinders": {"type": "array", "items": {"type": "object"}},
        "lines": {"type": "array", "items": {"title": "foxglove.LinePrimitive", "type": "object"}},
        "triangles": {"type": "array", "items": {"type": "object"}},
        "texts": {"type": "array", "items": {"type": "object"}},
        "models": {"type": "array", "items": {"type": "object"}}
      }
    }}
  }
}"##;

/// Thickness of a link's line (m): about a Panda link's diameter.
const LINK_THICKNESS: f64 = 0.08;
/// Cross-section of the carried bar (m).
const OBJECT_SECTION: f64 = 0.05;
/// Table top's thickness (m) and margin around the bases (m).
const TABLE: (f64, f64) = (0.04, 0.6);
/// The vehicle's box (m), for the picture only.
const VEHICLE: [f64; 3] = [1.4, 1.0, 0.6];
/// The nodule's diameter (m), for the picture only.
const NODULE: f64 = 0.12;
/// The seabed's square side (m): the vehicle's whole path to the nodule.
const SEABED: f64 = 80.0;

/// An RGBA colour.
fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": a })
}

fn vector(v: &Vector3<f64>) -> Value {
    json!({ "x": v.x, "y": v.y, "z": v.z })
}

fn pose(p: &Isometry3<f64>) -> Value {
    let q = p.rotation.coords;
    json!({
        "position": vector(&p.translation.vector),
        "orientation": { "x": q[0], "y": q[1], "z": q[2], "w": q[3] },
    })
}

/// An entity in `frame` that lives until replaced, locked to its frame.
fn entity(frame: &str, id: &str, primitives: &[(&str, Value)]) -> Value {
    let mut e = json!({
        "timestamp": { "sec": 0, "nsec": 0 },
        "frame_id": frame,
        "id": id,
        "lifetime": { "sec": 0, "nsec": 0 },
        "frame_locked": true,
        "metadata": [], "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
        "lines": [], "triangles": [], "texts": [], "models": [],
    });
    for (kind, primitive) in primitives {
        e[*kind]
            .as_array_mut()
            .expect("a primitive list")
            .push(primitive.clone());
    }
    e
}

fn cube(at: &Isometry3<f64>, size: Vector3<f64>, rgba: Value) -> Value {
    json!({ "pose": pose(at), "size": vector(&size), "color": rgba })
}

/// A line strip through `points`, in its entity's frame.
fn line(points: &[Vector3<f64>], rgba: Value) -> Value {
    json!({
        "type": 0,
        "pose": pose(&Isometry3::identity()),
        "thickness": LINK_THICKNESS,
        "scale_invariant": false,
        "points": points.iter().map(vector).collect::<Vec<_>>(),
        "color": rgba,
        "colors": [],
        "indices": [],
    })
}

/// Each link of `robot` as a line from its frame's origin to the next frame's (constant in
/// the link's frame for both arms: taken at the zero configuration). A Panda's run from
/// `panda_link0` to the hand's TCP; the Robust arm's from its base to the tool.
fn links(robot: &RobotFrames) -> Vec<Value> {
    let (poses, tool) = robot.chain(&RobotState::default());
    let n = robot.links.len();
    let (drawn, ends) = match robot.model {
        RobotModel::Panda(_) => (0..n - 1, poses[1..].to_vec()),
        RobotModel::Uvms(_) => (1..n, [&poses[2..], &[tool]].concat()),
    };
    let rgba = color(0.85, 0.85, 0.9, 1.0);
    drawn
        .zip(ends)
        .map(|(i, end)| {
            let strip = line(&[Vector3::zeros(), end.translation.vector], rgba.clone());
            let id = format!("{}/line", robot.links[i]);
            entity(&robot.links[i], &id, &[("lines", strip)])
        })
        .collect()
}

/// The scene of `mission`'s run.
pub fn scene(mission: &Mission, frames: &Frames) -> Value {
    let mut entities: Vec<Value> = frames.robots.iter().flat_map(links).collect();
    let world = &mission.world;
    let pandas: Vec<Vector3<f64>> = mission
        .robots
        .iter()
        .filter_map(|r| match r.model {
            RobotModel::Panda(p) => Some(p.base.translation.vector),
            RobotModel::Uvms(_) => None,
        })
        .collect();
    if !pandas.is_empty() {
        let lo = pandas
            .iter()
            .fold(Vector3::repeat(f64::INFINITY), |a, b| a.inf(b));
        let hi = pandas
            .iter()
            .fold(Vector3::repeat(f64::NEG_INFINITY), |a, b| a.sup(b));
        let mid = (lo + hi) / 2.0;
        let size = Vector3::new(
            hi.x - lo.x + 2.0 * TABLE.1,
            hi.y - lo.y + 2.0 * TABLE.1,
            TABLE.0,
        );
        let at = Isometry3::translation(mid.x, mid.y, world.table_z - TABLE.0 / 2.0);
        entities.push(entity(
            "world",
            "table",
            &[("cubes", cube(&at, size, color(0.55, 0.45, 0.35, 1.0)))],
        ));
    }
    if let Some(object) = &world.object {
        let size = Vector3::new(object.length, OBJECT_SECTION, OBJECT_SECTION);
        let bar = cube(&Isometry3::identity(), size, color(0.95, 0.6, 0.1, 1.0));
        entities.push(entity(OBJECT, "object", &[("cubes", bar)]));
    }
    for robot in &frames.robots {
        if let RobotModel::Uvms(_) = robot.model {
            let body = cube(
                &Isometry3::identity(),
                Vector3::from(VEHICLE),
                color(0.9, 0.8, 0.1, 0.8),
            );
            entities.push(entity(
                &robot.links[0],
                &format!("{}/body", robot.links[0]),
                &[("cubes", body)],
            ));
        }
    }
    if let Some(n) = world.nodule {
        let sphere = json!({
            "pose": pose(&Isometry3::translation(n.x, n.y, n.z)),
            "size": vector(&Vector3::repeat(NODULE)),
            "color": color(0.3, 0.25, 0.2, 1.0),
        });
        entities.push(entity("world", "nodule", &[("spheres", sphere)]));
    }
    if frames
        .robots
        .iter()
        .any(|r| matches!(r.model, RobotModel::Uvms(_)))
    {
        // Around the nodule (the vehicle's goal), 0.1 m thick below the seabed's level.
        let c = world.nodule.unwrap_or_default();
        let at = Isometry3::translation(c.x, c.y, world.seabed_z - 0.05);
        let floor = cube(
            &at,
            Vector3::new(SEABED, SEABED, 0.1),
            color(0.45, 0.4, 0.3, 1.0),
        );
        entities.push(entity("world", "seabed", &[("cubes", floor)]));
    }
    json!({ "deletions": [], "entities": entities })
}
