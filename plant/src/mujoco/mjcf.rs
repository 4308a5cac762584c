//! The MJCF of a mission's world, as text: each Panda from the vendored URDF on its base,
//! with its actuators; the table; the object with its mass; the welds of the grasp. Every
//! number is written in Rust's shortest round-trip form, so MuJoCo reads back the very
//! doubles (the same text always compiles to the same model).

use std::fmt::Write;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, UnitQuaternion};
use tandem_missions::{Mission, RobotModel};

use crate::mujoco::urdf::{JointKind, Origin, Urdf};

/// The vendored URDF's package prefix (`package://` + this).
pub const PACKAGE: &str = tandem_robots::model::PANDA_URDF_PACKAGE;
/// The vendored Panda: URDF, collision meshes, licence (robots/models/panda_description).
pub fn panda_dir() -> &'static Path {
    Path::new(tandem_robots::model::PANDA_MODEL_DIR)
}

/// Position gains of the joint servos (N m / rad): MuJoCo Menagerie's Panda.
pub const KP: [f64; 7] = [4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0];
/// Velocity gains (N m s / rad): Menagerie's, a tenth of the position gains.
pub const KV: [f64; 7] = [450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 200.0];
/// Joint torque limits (N m): Franka's published 87 and 12.
pub const TORQUE_LIMIT: [f64; 7] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
/// Rotor inertia reflected at each joint (kg m^2) and joint damping (N m s / rad):
/// Menagerie's.
pub const ARMATURE: f64 = 0.1;
pub const DAMPING: f64 = 1.0;
/// The longest physics step (s): a mission's tick is split into steps this short.
pub const MAX_STEP_S: f64 = 0.001;
/// The object's square cross-section (m): the mission gives only its length.
pub const OBJECT_SECTION_M: f64 = 0.04;

/// Names in the model, per arm `i`.
pub fn arm_prefix(i: usize) -> String {
    format!("a{i}_")
}
/// The body the weld of arm `i` holds the object by: the mission's tool frame.
pub fn tool_body(i: usize) -> String {
    format!("a{i}_tool")
}
/// Joint `j` (0-based) of arm `i`.
pub fn joint_name(i: usize, j: usize) -> String {
    format!("a{i}_panda_joint{}", j + 1)
}
/// The object's body and free joint.
pub const OBJECT: &str = "object";
/// The weld that holds the object on its stand until the grasp.
pub const STAND: &str = "stand";
/// The weld of arm `i`'s grasp.
pub fn grasp_weld(i: usize) -> String {
    format!("grasp{i}")
}

/// Physics steps per mission tick, and their length.
pub fn substeps(dt: f64) -> (usize, f64) {
    let n = (dt / MAX_STEP_S - 1e-9).ceil().max(1.0) as usize;
    (n, dt / n as f64)
}

fn quat(q: &UnitQuaternion<f64>) -> String {
    format!("{} {} {} {}", q.w, q.i, q.j, q.k)
}

fn xyz(v: &[f64; 3]) -> String {
    format!("{} {} {}", v[0], v[1], v[2])
}

fn pose(p: &Isometry3<f64>) -> String {
    let t = p.translation.vector;
    format!(
        "pos=\"{}\" quat=\"{}\"",
        xyz(&[t.x, t.y, t.z]),
        quat(&p.rotation)
    )
}

fn origin(o: &Origin) -> String {
    let (t, r) = o.parts();
    pose(&Isometry3::from_parts(t, r))
}

/// The whole world of `mission` (Pandas only: the mission compiler checks).
pub fn world(mission: &Mission, urdf: &Urdf) -> String {
    let (_, step) = substeps(mission.dt);
    let mut s = String::new();
    let _ = writeln!(s, "<mujoco model=\"{}\">", mission.name);
    s.push_str("<compiler angle=\"radian\" inertiafromgeom=\"false\" autolimits=\"true\"/>\n");
    // implicitfast: the servos' damping is integrated implicitly (stable at these gains);
    // a dense Jacobian: the weld forces are read from its rows.
    let _ = writeln!(
        s,
        "<option timestep=\"{step}\" integrator=\"implicitfast\" jacobian=\"dense\"/>"
    );
    s.push_str("<asset>\n");
    for l in &urdf.links {
        for (k, (file, _)) in l.meshes.iter().enumerate() {
            let _ = writeln!(
                s,
                "<mesh name=\"{}_{k}\" file=\"{}\"/>",
                l.name,
                file.display()
            );
        }
    }
    s.push_str("</asset>\n<worldbody>\n");
    let _ = writeln!(
        s,
        "<geom name=\"table\" type=\"plane\" size=\"3 3 0.01\" pos=\"0 0 {}\" contype=\"1\" conaffinity=\"1\"/>",
        mission.world.table_z
    );
    for (i, r) in mission.robots.iter().enumerate() {
        if let RobotModel::Panda(p) = &r.model {
            arm(&mut s, urdf, i, &p.base, &p.tool);
        }
    }
    if let Some(o) = &mission.world.object {
        object(&mut s, &o.pose, o.length, mission.plant.object_mass_kg);
    }
    s.push_str("</worldbody>\n");
    equality(&mut s, mission);
    actuators(&mut s, mission, urdf);
    s.push_str("</mujoco>\n");
    s
}

/// One arm: its base body (link 0) on the mission's base, then the chain.
fn arm(s: &mut String, urdf: &Urdf, i: usize, base: &Isometry3<f64>, tool: &Isometry3<f64>) {
    let p = arm_prefix(i);
    let _ = writeln!(s, "<body name=\"{p}base\" {}>", pose(base));
    link_content(s, urdf, "panda_link0", &p, tool);
    s.push_str("</body>\n");
}

/// A link's inertia, meshes, then its child links (the tool body under the flange).
fn link_content(s: &mut String, urdf: &Urdf, name: &str, p: &str, tool: &Isometry3<f64>) {
    if let Some(l) = urdf.link(name) {
        if let Some(i) = l.inertial.filter(|i| i.mass > 0.0) {
            // fullinertia takes no rotation: the tensor in link axes, R I R^T.
            let [xx, yy, zz, xy, xz, yz] = i.inertia;
            let t = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
            let (pos, rot) = i.origin.parts();
            let r = rot.to_rotation_matrix();
            let t = r.matrix() * t * r.matrix().transpose();
            let v = pos.vector;
            let _ = writeln!(
                s,
                "<inertial pos=\"{} {} {}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
                v.x,
                v.y,
                v.z,
                i.mass,
                t[(0, 0)],
                t[(1, 1)],
                t[(2, 2)],
                t[(0, 1)],
                t[(0, 2)],
                t[(1, 2)]
            );
        }
        for (k, (_, o)) in l.meshes.iter().enumerate() {
            // Seen, not touched: no contacts of the arms (docs/PHYSICS.md).
            let _ = writeln!(
                s,
                "<geom type=\"mesh\" mesh=\"{name}_{k}\" {} contype=\"0\" conaffinity=\"0\" group=\"1\"/>",
                origin(o)
            );
        }
    }
    if name == "panda_link8" {
        let _ = writeln!(s, "<body name=\"{p}tool\" {}/>", pose(tool));
    }
    for j in urdf.children(name) {
        // Gravity compensated in every moving link, as Franka's controller does.
        let _ = writeln!(
            s,
            "<body name=\"{p}{}\" {} gravcomp=\"1\">",
            j.child,
            origin(&j.origin)
        );
        if j.kind == JointKind::Revolute {
            let (lo, hi) = j
                .limit
                .unwrap_or((-std::f64::consts::PI, std::f64::consts::PI));
            let _ = writeln!(
                s,
                "<joint name=\"{p}{}\" type=\"hinge\" axis=\"{}\" range=\"{lo} {hi}\" armature=\"{ARMATURE}\" damping=\"{DAMPING}\"/>",
                j.name,
                xyz(&j.axis)
            );
        }
        // The fingers (prismatic) stay closed: the grasp is the weld.
        link_content(s, urdf, &j.child, p, tool);
        s.push_str("</body>\n");
    }
}

/// The object: a free box with the mission's length and mass, its centre the body origin.
fn object(s: &mut String, pose0: &Isometry3<f64>, length: f64, mass: f64) {
    let (a, b) = (length, OBJECT_SECTION_M);
    let ixx = mass / 12.0 * (b * b + b * b);
    let iyy = mass / 12.0 * (a * a + b * b);
    let _ = writeln!(s, "<body name=\"{OBJECT}\" {}>", pose(pose0));
    let _ = writeln!(s, "<freejoint name=\"{OBJECT}\"/>");
    let _ = writeln!(
        s,
        "<inertial pos=\"0 0 0\" mass=\"{mass}\" diaginertia=\"{ixx} {iyy} {iyy}\"/>"
    );
    let _ = writeln!(
        s,
        "<geom type=\"box\" size=\"{} {} {}\" contype=\"1\" conaffinity=\"1\"/>",
        a / 2.0,
        b / 2.0,
        b / 2.0
    );
    s.push_str("</body>\n");
}

/// The stand (object to world, on until the grasp) and one grasp weld per arm (off until
/// the grasp; its relative pose is set then). MuJoCo's default softness (solref 0.02 1,
/// solimp 0.9 0.95 0.001).
fn equality(s: &mut String, mission: &Mission) {
    if mission.world.object.is_none() {
        return;
    }
    s.push_str("<equality>\n");
    if let Some(o) = &mission.world.object {
        // Anchored at the object's centre (a weld at the world origin would hold it by a
        // lever of its distance from there).
        let t = o.pose.translation.vector;
        let _ = writeln!(
            s,
            "<weld name=\"{STAND}\" body1=\"{OBJECT}\" anchor=\"{}\" relpose=\"0 0 0 {}\"/>",
            xyz(&[t.x, t.y, t.z]),
            quat(&o.pose.rotation.inverse())
        );
    }
    for i in 0..mission.robots.len() {
        let _ = writeln!(
            s,
            "<weld name=\"{}\" body1=\"{}\" body2=\"{OBJECT}\" active=\"false\"/>",
            grasp_weld(i),
            tool_body(i)
        );
    }
    s.push_str("</equality>\n");
}

/// Per joint an integrated-velocity servo: the command (rad/s) integrates into a
/// reference position (the activation, kept inside the joint's range), which a PD with
/// Menagerie's gains tracks within Franka's torque limits. `actearly`: the force of a step
/// uses the reference of that step's command.
fn actuators(s: &mut String, mission: &Mission, urdf: &Urdf) {
    s.push_str("<actuator>\n");
    for (i, r) in mission.robots.iter().enumerate() {
        let RobotModel::Panda(p) = &r.model else {
            continue;
        };
        for j in 0..7 {
            let name = format!("panda_joint{}", j + 1);
            let (lo, hi) = urdf
                .joints
                .iter()
                .find(|x| x.name == name)
                .and_then(|x| x.limit)
                .unwrap_or((p.q_min[j], p.q_max[j]));
            let _ = writeln!(
                s,
                "<general name=\"a{i}_servo{}\" joint=\"{}\" dyntype=\"integrator\" gaintype=\"fixed\" biastype=\"affine\" gainprm=\"{}\" biasprm=\"0 {} {}\" actrange=\"{lo} {hi}\" actearly=\"true\" ctrlrange=\"{} {}\" forcerange=\"{} {}\"/>",
                j + 1,
                joint_name(i, j),
                KP[j],
                -KP[j],
                -KV[j],
                -p.qdot_max[j],
                p.qdot_max[j],
                -TORQUE_LIMIT[j],
                TORQUE_LIMIT[j]
            );
        }
    }
    s.push_str("</actuator>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tick_splits_into_steps_of_at_most_a_millisecond() {
        assert_eq!(substeps(0.001), (1, 0.001));
        assert_eq!(substeps(0.005), (5, 0.001));
        assert_eq!(substeps(0.0025).0, 3);
        assert_eq!(substeps(0.0005), (1, 0.0005));
    }
}
