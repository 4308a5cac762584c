//! What a controller knows of its robots at one tick: poses and Jacobians, computed once
//! from the plant state and shared by every task.

use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
use tandem_messages::{ObjectState, PlantState, RobotState};
use tandem_robots::frames::skew;
use tandem_robots::panda::PandaFrame;
use tandem_robots::uvms::VehiclePose;

use crate::mission::{Mission, RobotModel};

/// Vehicle quantities (UVMS only).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleView {
    /// Vehicle pose `eta` (world).
    pub pose: VehiclePose,
    /// `wRv`.
    pub rotation: Matrix3<f64>,
    /// Altitude above the seabed, from the plant's sensor (m).
    pub altitude: f64,
    /// Arm base origin (world).
    pub arm_base: Vector3<f64>,
    /// Arm base origin in the vehicle frame.
    pub mount: Vector3<f64>,
}

/// The grasped object as this robot sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectView<const N: usize> {
    /// Object pose implied by this robot's tool: `wTt tTo`.
    pub pose: Isometry3<f64>,
    /// Object twist from the controls: `[I 0; -[r x] I] J_t`, `r` from tool to object.
    pub jacobian: SMatrix<f64, 6, N>,
}

/// One robot in a controller's control vector.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotView<const N: usize> {
    /// Index in the mission.
    pub robot: usize,
    /// First column of this robot in the controller's `ydot`.
    pub offset: usize,
    /// Its model.
    pub model: RobotModel,
    /// Joint positions (rad).
    pub q: SVector<f64, 7>,
    /// Tool pose (world).
    pub tool: Isometry3<f64>,
    /// Tool Jacobian (world axes, `[w; v]` rows), placed in the controller's columns.
    pub tool_jacobian: SMatrix<f64, 6, N>,
    /// Vehicle quantities (UVMS only).
    pub vehicle: Option<VehicleView>,
    /// Stored at grasp: `tTo = inverse(wTt) wTo`.
    pub tool_to_object: Option<Isometry3<f64>>,
    /// The grasped object as this robot's tool implies it (once grasped).
    pub object: Option<ObjectView<N>>,
}

/// A controller's view of its robots.
#[derive(Clone, Debug, PartialEq)]
pub struct View<const N: usize> {
    /// The controller's robots, in the order of its control vector.
    pub robots: Vec<RobotView<N>>,
    /// Height of the table (m): tool altitudes are above it.
    pub table_z: f64,
}

/// Object pose from an [`ObjectState`].
pub fn object_pose(o: &ObjectState) -> Isometry3<f64> {
    let [x, y, z, w] = o.orientation;
    Isometry3::from_parts(
        Translation3::new(o.position[0], o.position[1], o.position[2]),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
    )
}

/// Writes `pose` into an [`ObjectState`]'s position and orientation.
pub fn set_object_pose(o: &mut ObjectState, pose: &Isometry3<f64>) {
    let p = pose.translation.vector;
    let q = pose.rotation.coords; // [x, y, z, w]
    o.position = [p.x, p.y, p.z];
    o.orientation = [q[0], q[1], q[2], q[3]];
}

/// Robot `i`'s tool-to-object transform, as the plant keeps it in the state since the grasp.
pub fn grasp_of(o: &ObjectState, i: usize) -> Isometry3<f64> {
    let g = o.grasp[i];
    // Stored from a unit quaternion: taken back bit for bit, without renormalizing.
    Isometry3::from_parts(
        Translation3::new(g[0], g[1], g[2]),
        UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(g[6], g[3], g[4], g[5])),
    )
}

/// Writes robot `i`'s tool-to-object transform into the state (at the grasp).
pub fn set_grasp(o: &mut ObjectState, i: usize, tool_to_object: &Isometry3<f64>) {
    let (t, q) = (
        tool_to_object.translation.vector,
        tool_to_object.rotation.coords,
    );
    o.grasp[i] = [t.x, t.y, t.z, q[0], q[1], q[2], q[3]];
}

/// A robot's kinematics at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics<const N: usize> {
    /// Tool pose (world).
    pub tool: Isometry3<f64>,
    /// Tool Jacobian (world, `[w; v]` rows), in the columns from the given offset.
    pub jacobian: SMatrix<f64, 6, N>,
    /// The vehicle pose and the arm mount `vTb` (UVMS only).
    pub vehicle: Option<(VehiclePose, Isometry3<f64>)>,
}

/// Tool pose and Jacobian (world, the robot's own columns from `offset`) from its state.
pub fn robot_kinematics<const N: usize>(
    model: &RobotModel,
    state: &RobotState,
    offset: usize,
) -> Kinematics<N> {
    let q = SVector::<f64, 7>::from(state.q);
    let mut jacobian = SMatrix::<f64, 6, N>::zeros();
    match model {
        RobotModel::Panda(p) => {
            let (tool, j) = p.jacobian(&q, PandaFrame::Tool);
            jacobian.fixed_view_mut::<6, 7>(0, offset).copy_from(&j);
            Kinematics {
                tool,
                jacobian,
                vehicle: None,
            }
        }
        RobotModel::Uvms(u) => {
            let vehicle = VehiclePose::from_eta(state.vehicle);
            let (tool, j) = u.tool_jacobian(&q, &vehicle);
            jacobian.fixed_view_mut::<6, 13>(0, offset).copy_from(&j);
            Kinematics {
                tool,
                jacobian,
                vehicle: Some((vehicle, u.mount)),
            }
        }
    }
}

impl<const N: usize> View<N> {
    /// A view of `robots` (mission indices, in control-vector order), at their initial state.
    pub fn new(mission: &Mission, robots: &[usize]) -> Self {
        let mut offset = 0;
        let views = robots
            .iter()
            .map(|&r| {
                let model = mission.robots[r].model;
                let view = RobotView {
                    robot: r,
                    offset,
                    model,
                    q: mission.robots[r].q0,
                    tool: Isometry3::identity(),
                    tool_jacobian: SMatrix::zeros(),
                    vehicle: None,
                    tool_to_object: None,
                    object: None,
                };
                offset += model.dof();
                view
            })
            .collect();
        assert_eq!(
            offset, N,
            "controller of {N} control variables given robots with {offset}"
        );
        Self {
            robots: views,
            table_z: mission.world.table_z,
        }
    }

    /// Recomputes every pose and Jacobian from the plant state. No allocation.
    pub fn update(&mut self, state: &PlantState) {
        for rv in &mut self.robots {
            let s = &state.robots[rv.robot];
            rv.q = SVector::from(s.q);
            let Kinematics {
                tool,
                jacobian: jac,
                vehicle,
            } = robot_kinematics::<N>(&rv.model, s, rv.offset);
            rv.tool = tool;
            rv.tool_jacobian = jac;
            rv.vehicle = vehicle.map(|(pose, mount)| {
                let rotation = *pose.isometry().rotation.to_rotation_matrix().matrix();
                let m = mount.translation.vector;
                VehicleView {
                    pose,
                    rotation,
                    altitude: s.altitude,
                    arm_base: pose.position + rotation * m,
                    mount: m,
                }
            });
            rv.object = rv.tool_to_object.map(|t_to| {
                let pose = tool * t_to;
                let r = pose.translation.vector - tool.translation.vector;
                let mut jacobian = jac;
                // v_o = v_t + w_t x r = v_t - [r x] w_t
                let shift = -skew(&r) * jac.fixed_rows::<3>(0);
                let mut lin = jacobian.fixed_rows_mut::<3>(3);
                lin += shift;
                ObjectView { pose, jacobian }
            });
        }
    }

    /// Stores each robot's tool-to-object transform for the object at `object` (world);
    /// call [`Self::update`] first so that the tool poses are current.
    pub fn grasp(&mut self, object: &Isometry3<f64>) {
        for rv in &mut self.robots {
            rv.tool_to_object = Some(rv.tool.inverse() * object);
        }
    }

    /// Takes each robot's tool-to-object transform from a state in which the plant holds
    /// the object already (a controller that started after the grasp).
    pub fn grasp_from(&mut self, object: &ObjectState) {
        for rv in &mut self.robots {
            rv.tool_to_object = Some(grasp_of(object, rv.robot));
        }
    }

    /// The view of mission robot `robot`.
    pub fn robot(&self, robot: usize) -> &RobotView<N> {
        self.robots
            .iter()
            .find(|r| r.robot == robot)
            .expect("task robot belongs to this controller")
    }
}
