//! The Foxglove messages of a recording and the live view: `foxglove.FrameTransforms`
//! (every link of every robot and the object, from a plant state) and `foxglove.Log` (a
//! process event), with their JSON Schemas.

use nalgebra::Vector3;
use nalgebra::{Isometry3, SVector};
use serde_json::json;
use tandem_messages::topics::{Msg, EVENTS, PLANT_STATE};
use tandem_messages::RobotState;
use tandem_messages::{EventKind, PlantState, ProcessEvent};
use tandem_missions::view::{grasp_of, object_pose};
use tandem_missions::{Mission, RobotModel};
use tandem_robots::panda::PANDA_FLANGE_OFFSET;
use tandem_robots::uvms::VehiclePose;

/// JSON Schema of `foxglove.FrameTransforms` (the 3D panel reads `/tf` by it).
pub const FRAME_TRANSFORMS_SCHEMA: &str = r#"{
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
pub const LOG_SCHEMA: &str = r#"{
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

/// A Foxglove `time`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// The rest, in nanoseconds.
    pub nsec: u64,
}

/// A Foxglove `time` of `ns` nanoseconds.
fn time_of(ns: u64) -> Time {
    Time {
        sec: ns / 1_000_000_000,
        nsec: ns % 1_000_000_000,
    }
}

/// A `foxglove.Vector3`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Vector {
    x: f64,
    y: f64,
    z: f64,
}

/// A `foxglove.Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

/// A `foxglove.FrameTransform`, its frame names borrowed from [`Frames`]: typed, so that
/// a state's transforms are encoded without building a JSON tree (the view and the logger
/// make one 30 to 100 times a second).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FrameTransform<'a> {
    /// When.
    pub timestamp: Time,
    /// The parent frame.
    pub parent_frame_id: &'a str,
    /// The child frame.
    pub child_frame_id: &'a str,
    /// The child's origin in the parent.
    pub translation: Vector,
    /// The child's orientation in the parent.
    pub rotation: Quaternion,
}

/// A `foxglove.FrameTransforms`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FrameTransforms<'a> {
    /// Every transform of the state.
    pub transforms: Vec<FrameTransform<'a>>,
}

/// A `foxglove.FrameTransform` of `child` in `parent` at `ns`.
fn transform<'a>(
    ns: u64,
    parent: &'a str,
    child: &'a str,
    pose: &Isometry3<f64>,
) -> FrameTransform<'a> {
    let t = pose.translation.vector;
    let q = pose.rotation.coords;
    FrameTransform {
        timestamp: time_of(ns),
        parent_frame_id: parent,
        child_frame_id: child,
        translation: Vector {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        rotation: Quaternion {
            x: q[0],
            y: q[1],
            z: q[2],
            w: q[3],
        },
    }
}

/// The frame names of one robot, made once so that a state's transforms name them without
/// formatting: a Panda's are franka_description's URDF links (`left/panda_link3`), the
/// UVMS's its vehicle, arm base and joints.
#[derive(Clone, Debug)]
pub struct RobotFrames {
    /// The robot's name and model.
    pub name: String,
    /// Its model.
    pub model: RobotModel,
    /// The base (Panda: `panda_link0`; UVMS: `vehicle`), then one frame per link, each a
    /// child of the one before; the tool and the hand frames follow (see [`Frames`]).
    pub links: Vec<String>,
    /// The controlled tool frame (`<robot>/tool`).
    pub tool: String,
    /// The object's grasp frame of this robot (`<robot>/grasp`), in the object.
    pub grasp: String,
}

/// A Panda's fixed frames after link 7, as in franka_description's URDF.
const PANDA_AFTER_LINK7: [&str; 3] = ["panda_link8", "panda_hand", "panda_hand_tcp"];

impl RobotFrames {
    /// The frames of robot `name`.
    pub fn new(name: &str, model: RobotModel) -> Self {
        let links = match model {
            RobotModel::Panda(_) => (0..8)
                .map(|i| format!("{name}/panda_link{i}"))
                .chain(PANDA_AFTER_LINK7.iter().map(|l| format!("{name}/{l}")))
                .collect(),
            RobotModel::Uvms(_) => ["vehicle".to_string(), "arm_base".to_string()]
                .into_iter()
                .chain((1..8).map(|i| format!("arm_link{i}")))
                .map(|l| format!("{name}/{l}"))
                .collect(),
        };
        Self {
            name: name.to_string(),
            model,
            links,
            tool: format!("{name}/tool"),
            grasp: format!("{name}/grasp"),
        }
    }

    /// Each link's pose in the one before it (the first in the world), and the tool's in
    /// the last arm link, at state `r`.
    pub fn chain(&self, r: &RobotState) -> (Vec<Isometry3<f64>>, Isometry3<f64>) {
        let q = SVector::<f64, 7>::from(r.q);
        match self.model {
            RobotModel::Panda(p) => {
                let links = p.links_in_base(&q);
                let mut poses = vec![p.base, links[0]];
                poses.extend(links.windows(2).map(|w| w[0].inverse() * w[1]));
                let flange = Isometry3::translation(0.0, 0.0, PANDA_FLANGE_OFFSET);
                let hand = Isometry3::rotation(Vector3::z() * -std::f64::consts::FRAC_PI_4);
                let tcp = hand.inverse() * tandem_robots::panda::franka_hand_tcp();
                poses.extend([flange, hand, tcp]);
                (poses, p.tool)
            }
            RobotModel::Uvms(u) => {
                let links = u.arm.links(&q);
                let mut poses = vec![
                    VehiclePose::from_eta(r.vehicle).isometry(),
                    u.mount,
                    links[0],
                ];
                poses.extend(links.windows(2).map(|w| w[0].inverse() * w[1]));
                (poses, links[6].inverse() * u.arm.pose(&q))
            }
        }
    }

    /// The frame the tool hangs from: a Panda's link 8 (the flange), the Robust arm's last
    /// joint (both the ninth of [`Self::links`]).
    pub fn tool_parent(&self) -> &str {
        &self.links[8]
    }
}

/// The frames of a run's robots and its object: what `/tf` holds for one plant state.
#[derive(Clone, Debug)]
pub struct Frames {
    /// Every robot's, by mission index.
    pub robots: Vec<RobotFrames>,
    /// Whether the mission has an object (frame `object`).
    pub has_object: bool,
}

impl Frames {
    /// The frames of `mission`'s run.
    pub fn of(mission: &Mission) -> Self {
        Self {
            robots: mission
                .robots
                .iter()
                .map(|r| RobotFrames::new(&r.name, r.model))
                .collect(),
            has_object: mission.world.object.is_some(),
        }
    }

    /// The `foxglove.FrameTransforms` of `s` at `ns`: every robot's links from the world
    /// down to its tool, the object, and each robot's grasp frame in it once grasped.
    pub fn transforms(&self, ns: u64, s: &PlantState) -> FrameTransforms<'_> {
        let mut transforms = Vec::with_capacity(14 * self.robots.len() + 3);
        for (i, robot) in self.robots.iter().enumerate() {
            let (poses, tool) = robot.chain(&s.robots[i]);
            let mut parent = "world";
            for (pose, child) in poses.iter().zip(&robot.links) {
                transforms.push(transform(ns, parent, child, pose));
                parent = child;
            }
            transforms.push(transform(ns, robot.tool_parent(), &robot.tool, &tool));
        }
        if self.has_object {
            transforms.push(transform(ns, "world", OBJECT, &object_pose(&s.object)));
            if s.object.attached != 0 {
                for (i, robot) in self.robots.iter().enumerate() {
                    let grasp = grasp_of(&s.object, i).inverse();
                    transforms.push(transform(ns, OBJECT, &robot.grasp, &grasp));
                }
            }
        }
        FrameTransforms { transforms }
    }
}

/// The object's frame.
pub const OBJECT: &str = "object";

/// `e` as a `foxglove.Log` at `ns`.
pub fn log(ns: u64, e: &ProcessEvent) -> serde_json::Value {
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

/// How a message shows on its Foxglove channel.
pub enum Shown<'a> {
    /// A plant state: itself, and the frames on `/tf` it implies.
    State(&'a PlantState),
    /// An event, as a `foxglove.Log`.
    Event(&'a ProcessEvent),
    /// Any other message, as itself.
    Plain,
}

/// How `msg` shows.
pub fn shown<'a>(msg: Msg<'a>) -> Shown<'a> {
    if let Some(s) = PLANT_STATE.payload(msg) {
        Shown::State(s)
    } else if let Some(e) = EVENTS.payload(msg) {
        Shown::Event(e)
    } else {
        Shown::Plain
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;
    use tandem_robots::PandaFrame;

    /// Each frame's world pose, composed from `/tf`'s parent links.
    fn world_poses(tf: &FrameTransforms<'_>) -> HashMap<String, Isometry3<f64>> {
        let tf = serde_json::to_value(tf).unwrap();
        let mut parents = HashMap::new();
        for t in tf["transforms"].as_array().unwrap() {
            let v = |k: &str| t["translation"][k].as_f64().unwrap();
            let r = |k: &str| t["rotation"][k].as_f64().unwrap();
            let pose = Isometry3::from_parts(
                nalgebra::Translation3::new(v("x"), v("y"), v("z")),
                nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
                    r("w"),
                    r("x"),
                    r("y"),
                    r("z"),
                )),
            );
            let child = t["child_frame_id"].as_str().unwrap().to_string();
            let parent = t["parent_frame_id"].as_str().unwrap().to_string();
            assert!(
                parents.insert(child, (parent, pose)).is_none(),
                "one parent each"
            );
        }
        fn resolve(f: &str, p: &HashMap<String, (String, Isometry3<f64>)>) -> Isometry3<f64> {
            match p.get(f) {
                None => Isometry3::identity(), // the world
                Some((parent, pose)) => resolve(parent, p) * pose,
            }
        }
        parents
            .keys()
            .map(|f| (f.clone(), resolve(f, &parents)))
            .collect()
    }

    fn close(a: &Isometry3<f64>, b: &Isometry3<f64>) -> bool {
        (a.to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-12
    }

    #[test]
    fn every_panda_link_and_tool_is_where_the_kinematics_put_it() {
        let mission = tandem_testkit::mission("cooperative");
        let frames = Frames::of(&mission);
        let mut s = PlantState::default();
        s.robots[0].q = [0.1, -0.4, 0.2, -2.0, 0.3, 1.6, 0.5];
        s.robots[1].q = [-0.2, 0.3, -0.1, -1.8, -0.2, 1.9, -0.4];
        s.object.orientation = [0.0, 0.0, 0.0, 1.0];
        s.object.attached = 1;
        s.object.grasp[1] = [0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let poses = world_poses(&frames.transforms(0, &s));
        for (i, r) in mission.robots.iter().enumerate() {
            let RobotModel::Panda(p) = r.model else {
                panic!("a Panda")
            };
            let q = SVector::<f64, 7>::from(s.robots[i].q);
            let name = &r.name;
            let link7 = &poses[&format!("{name}/panda_link7")];
            assert!(
                close(link7, &p.pose(&q, PandaFrame::Link7)),
                "{name} link 7"
            );
            let link8 = &poses[&format!("{name}/panda_link8")];
            assert!(
                close(link8, &p.pose(&q, PandaFrame::Flange)),
                "{name} flange"
            );
            let tool = &poses[&format!("{name}/tool")];
            assert!(close(tool, &p.pose(&q, PandaFrame::Tool)), "{name} tool");
            let tcp = &poses[&format!("{name}/panda_hand_tcp")];
            assert!(close(tcp, tool), "the shipped tool is the hand's TCP");
        }
        // Right's grasp frame, in the object, is where right's tool holds it.
        let grasp = &poses["right/grasp"];
        let object = object_pose(&s.object);
        assert!(close(grasp, &(object * grasp_of(&s.object, 1).inverse())));
        assert_eq!(
            poses.len(),
            2 * 12 + 1 + 2,
            "11 links and a tool each, object, grasps"
        );
    }

    #[test]
    fn the_uvms_arm_ends_at_its_tool() {
        let mission = tandem_testkit::mission("uvms_nodule");
        let frames = Frames::of(&mission);
        let mut s = PlantState::default();
        s.robots[0].q = [0.3, 0.2, -0.1, -1.0, 0.2, 0.4, -1.2];
        s.robots[0].vehicle = [10.0, 30.0, -35.0, 0.1, -0.05, 1.2];
        let poses = world_poses(&frames.transforms(0, &s));
        let RobotModel::Uvms(u) = mission.robots[0].model else {
            panic!("a UVMS")
        };
        let q = SVector::<f64, 7>::from(s.robots[0].q);
        let vehicle = VehiclePose::from_eta(s.robots[0].vehicle).isometry();
        let name = &mission.robots[0].name;
        let tool = &poses[&format!("{name}/tool")];
        assert!(close(tool, &(vehicle * u.mount * u.arm.pose(&q))));
        assert_eq!(poses.len(), 10, "vehicle, arm base, 7 joints, tool");
    }

    #[test]
    fn every_scene_entity_hangs_from_a_frame_of_the_tf() {
        for config in ["cooperative", "uvms_nodule"] {
            let mission = tandem_testkit::mission(config);
            let frames = Frames::of(&mission);
            let mut s = PlantState::default();
            s.object.orientation = [0.0, 0.0, 0.0, 1.0];
            let tf = world_poses(&frames.transforms(0, &s));
            let scene = crate::scene::scene(&mission, &frames);
            let entities = scene["entities"].as_array().unwrap();
            assert!(entities.len() > 5, "{config}: {} entities", entities.len());
            for e in entities {
                let frame = e["frame_id"].as_str().unwrap();
                assert!(
                    frame == "world" || tf.contains_key(frame),
                    "{config}: {frame}"
                );
            }
        }
    }
}
