//! What a controller knows of its robots at one tick: poses and Jacobians, computed once
//! from the plant state and shared by every task.

use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
use tandem_messages::{ObjectState, PlantState, RobotState};
use tandem_robots::frames::skew;
use tandem_robots::panda::PandaFrame;
use tandem_robots::uvms::VehiclePose;

use crate::model::{Mission, RobotModel, Scheme};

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
    /// The course scheme only: the object Jacobian the course's first pass uses (see
    /// [`CourseJacobian`]).
    pub first_pass_jacobian: Option<SMatrix<f64, 6, N>>,
}

/// What the course code's first (non-cooperative) pass takes for an arm's object Jacobian.
///
/// The course caches `wJo` and refreshes it only after the first pass of a cooperative
/// tick. Its object task also fills the empty cache at tick 0, from the tool Jacobian (the
/// tool-to-object transform is still the identity then). So its first pass uses the tool
/// Jacobian at the start pose in the grasp tick, and the object Jacobian of the previous
/// tick after that. The second pass, the reported twist and `H` use the current one.
#[derive(Clone, Debug, PartialEq)]
pub struct CourseJacobian<const N: usize> {
    /// The tool Jacobian at the mission's start state.
    start_tool: SMatrix<f64, 6, N>,
    /// The object Jacobian of the tick before the last update's (tick, Jacobian).
    previous: Option<(u64, SMatrix<f64, 6, N>)>,
    /// The last update's (tick, object Jacobian).
    current: Option<(u64, SMatrix<f64, 6, N>)>,
}

impl<const N: usize> CourseJacobian<N> {
    /// Records tick `tick`'s object Jacobian (updates within one tick replace each other)
    /// and returns the one the course's first pass uses in it.
    ///
    /// A controller restarted mid-transport has no previous tick and takes the start tool
    /// Jacobian there too: only the course variant, only in that tick.
    pub fn record(&mut self, tick: u64, jacobian: &SMatrix<f64, 6, N>) -> SMatrix<f64, 6, N> {
        if self.current.is_some_and(|(t, _)| t != tick) {
            self.previous = self.current;
        }
        self.current = Some((tick, *jacobian));
        match self.previous {
            Some((t, j)) if t + 1 == tick => j,
            _ => self.start_tool,
        }
    }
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
    /// The course scheme only: its first pass's object Jacobian.
    pub course: Option<CourseJacobian<N>>,
}

/// A controller's view of its robots.
#[derive(Clone, Debug, PartialEq)]
pub struct View<const N: usize> {
    /// The controller's robots, in the order of its control vector.
    pub robots: Vec<RobotView<N>>,
    /// Height of the table (m): tool altitudes are above it.
    pub table_z: f64,
    /// Whether the tasks are applied for the first (or only) pass of the tick: set by
    /// [`Self::update`], cleared by [`Self::begin_second_pass`].
    pub first_pass: bool,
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
                let course = (mission.coordination.scheme == Scheme::Course).then(|| {
                    let robot = &mission.robots[r];
                    let mut start = RobotState {
                        q: robot.q0.into(),
                        ..RobotState::default()
                    };
                    if let Some(v) = robot.vehicle0 {
                        start.vehicle = v.eta();
                    }
                    CourseJacobian {
                        start_tool: robot_kinematics::<N>(&model, &start, offset).jacobian,
                        previous: None,
                        current: None,
                    }
                });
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
                    course,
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
            first_pass: true,
        }
    }

    /// The tasks are about to be applied for the second pass of a cooperative tick.
    pub fn begin_second_pass(&mut self) {
        self.first_pass = false;
    }

    /// Recomputes every pose and Jacobian from the plant state. No allocation.
    pub fn update(&mut self, state: &PlantState) {
        self.first_pass = true;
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
                ObjectView {
                    pose,
                    jacobian,
                    first_pass_jacobian: None,
                }
            });
            if let (Some(o), Some(c)) = (rv.object.as_mut(), rv.course.as_mut()) {
                o.first_pass_jacobian = Some(c.record(state.header.tick, &o.jacobian));
            }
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
