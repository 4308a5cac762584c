//! The robots of a mission and their static world.

use nalgebra::{Isometry3, SVector, Vector3};
use tandem_robots::panda::Panda;
use tandem_robots::uvms::{Uvms, VehiclePose};

/// A robot model with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RobotModel {
    /// A Franka Panda on its base, with its tool (7 joints).
    Panda(Panda),
    /// The underwater vehicle with the Robust arm (7 joints, 6 vehicle velocities).
    Uvms(Uvms),
}

impl RobotModel {
    /// Control variables of this robot: 7 for an arm, 13 for the UVMS.
    pub fn dof(&self) -> usize {
        match self {
            RobotModel::Panda(_) => 7,
            RobotModel::Uvms(_) => 13,
        }
    }

    /// Joint limits `(q_min, q_max)`.
    pub fn joint_limits(&self) -> (SVector<f64, 7>, SVector<f64, 7>) {
        match self {
            RobotModel::Panda(p) => (p.q_min, p.q_max),
            RobotModel::Uvms(u) => (u.arm.q_min, u.arm.q_max),
        }
    }

    /// Joint velocity limits, where the model has them.
    pub fn joint_velocity_limits(&self) -> Option<SVector<f64, 7>> {
        match self {
            RobotModel::Panda(p) => Some(p.qdot_max),
            RobotModel::Uvms(_) => None,
        }
    }
}

/// One robot of the mission.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// Its unique name (tasks, controllers and topics refer to it).
    pub name: String,
    /// The model with its base and tool.
    pub model: RobotModel,
    /// Initial joint positions.
    pub q0: SVector<f64, 7>,
    /// Initial vehicle pose (UVMS only).
    pub vehicle0: Option<VehiclePose>,
}

/// The carried object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectSpec {
    /// Initial pose of the object centre.
    pub pose: Isometry3<f64>,
    /// Length along the object's x axis (m).
    pub length: f64,
}

/// The static world.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    /// Height of the table the Pandas stand on (end-effector altitude is above it).
    pub table_z: f64,
    /// Depth of the flat seabed (vehicle altitude is above it).
    pub seabed_z: f64,
    /// Position of the nodule the UVMS reaches for (world, m).
    pub nodule: Option<Vector3<f64>>,
    /// The object the arms carry, if any.
    pub object: Option<ObjectSpec>,
}
