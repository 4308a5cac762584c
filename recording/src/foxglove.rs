//! The Foxglove messages of a recording: `foxglove.FrameTransforms` (every robot's frames
//! and the object, from a plant state) and `foxglove.Log` (a process event), with their
//! JSON Schemas.

use nalgebra::{Isometry3, SVector};
use serde_json::json;
use tandem_messages::{EventKind, PlantState, ProcessEvent};
use tandem_missions::view::object_pose;
use tandem_missions::RobotModel;
use tandem_robots::uvms::VehiclePose;

/// JSON Schema of `foxglove.FrameTransforms` (the 3D panel reads `/tf` by it).
pub(crate) const FRAME_TRANSFORMS_SCHEMA: &str = r#"{
  "title": "foxglove.FrameTransforms",
  "description": "An array of FrameTransform messages",
  "type": "object",
  "properties": {
    "transforms": {
      "type": "array",
      "items": {
        "title": "foxglove.FrameTransform",
        "type": "object",
        "properties": {
          "timestamp": {"type": "object", "title": "time", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
          "parent_frame_id": {"type": "string"},
          "child_frame_id": {"type": "string"},
          "translation": {"title": "foxglove.Vector3", "type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
          "rotation": {"title": "foxglove.Quaternion", "type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}}
        }
      }
    }
  }
}"#;

/// JSON Schema of `foxglove.Log` (the log panel reads `/events` by it).
pub(crate) const LOG_SCHEMA: &str = r#"{
  "title": "foxglove.Log",
  "description": "A log message",
  "type": "object",
  "properties": {
    "timestamp": {"type": "object", "title": "time", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
    "level": {"title": "foxglove.LogLevel", "description": "0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal", "oneOf": [{"const": 0}, {"const": 1}, {"const": 2}, {"const": 3}, {"const": 4}, {"const": 5}]},
    "message": {"type": "string"},
    "name": {"type": "string"},
    "file": {"type": "string"},
    "line": {"type": "integer", "minimum": 0}
  }
}"#;

/// A Foxglove `time` of `ns` nanoseconds.
fn time_of(ns: u64) -> serde_json::Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

/// A `foxglove.FrameTransform` of `child` in `parent` at `ns`.
fn transform(ns: u64, parent: &str, child: &str, pose: &Isometry3<f64>) -> serde_json::Value {
    let t = pose.translation.vector;
    let q = pose.rotation.coords;
    json!({
        "timestamp": time_of(ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": { "x": t.x, "y": t.y, "z": t.z },
        "rotation": { "x": q[0], "y": q[1], "z": q[2], "w": q[3] },
    })
}

/// The frames of `s` at `ns`: each robot's base (Panda: flange and tool in it; UVMS:
/// vehicle, arm base and tool), and the object's pose when the mission has one.
pub(crate) fn frame_transforms(
    ns: u64,
    robots: &[(String, RobotModel)],
    has_object: bool,
    s: &PlantState,
) -> serde_json::Value {
    let mut transforms = Vec::with_capacity(4 * robots.len() + 1);
    for (i, (name, model)) in robots.iter().enumerate() {
        let r = &s.robots[i];
        let q = SVector::<f64, 7>::from(r.q);
        match model {
            RobotModel::Panda(p) => {
                transforms.push(transform(ns, "world", &format!("{name}/base"), &p.base));
                let tool = p.pose_in_base(&q, tandem_robots::PandaFrame::Tool);
                let flange = p.pose_in_base(&q, tandem_robots::PandaFrame::Flange);
                transforms.push(transform(
                    ns,
                    &format!("{name}/base"),
                    &format!("{name}/flange"),
                    &flange,
                ));
                transforms.push(transform(
                    ns,
                    &format!("{name}/base"),
                    &format!("{name}/tool"),
                    &tool,
                ));
            }
            RobotModel::Uvms(u) => {
                let v = VehiclePose::from_eta(r.vehicle);
                transforms.push(transform(
                    ns,
                    "world",
                    &format!("{name}/vehicle"),
                    &v.isometry(),
                ));
                transforms.push(transform(
                    ns,
                    &format!("{name}/vehicle"),
                    &format!("{name}/arm_base"),
                    &u.mount,
                ));
                transforms.push(transform(
                    ns,
                    &format!("{name}/arm_base"),
                    &format!("{name}/tool"),
                    &u.arm.pose(&q),
                ));
            }
        }
    }
    if has_object {
        transforms.push(transform(ns, "world", "object", &object_pose(&s.object)));
    }
    json!({ "transforms": transforms })
}

/// `e` as a `foxglove.Log` at `ns`.
pub(crate) fn log(ns: u64, e: &ProcessEvent) -> serde_json::Value {
    // foxglove.Log levels: 2 info, 3 warning, 4 error.
    let level = match e.kind() {
        Ok(EventKind::Fault | EventKind::GaveUp) => 4,
        Ok(EventKind::Exited | EventKind::Restarted) => 3,
        _ => 2,
    };
    json!({
        "timestamp": time_of(ns),
        "level": level,
        "message": e.text(),
        "name": e.process_name(),
        "file": "",
        "line": 0,
    })
}
