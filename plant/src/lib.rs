//! The plant: the simulated world. It integrates the robots' commands, carries the grasped
//! object, measures grasp stress and vehicle altitude, and refuses bad commands.
//!
//! The in-process simulation and the plant process step a [`World`] alike: this kinematic
//! [`Plant`], or the MuJoCo world of [`mujoco`] (feature `mujoco`). The process is
//! [`PlantNode`], its decisions the small types of [`choice`], [`epoch`], [`timing`] and
//! [`report`]; the grasp's internal wrench is [`force`]'s.

pub mod choice;
pub mod engine;
pub mod epoch;
pub mod force;
#[cfg(feature = "mujoco")]
pub mod mujoco;
pub mod node;
pub mod process;
pub mod report;
pub mod timing;
pub mod world;

pub use node::{PlantError, PlantNode, PlantOptions};
pub use world::{World, WorldError};

// The unit tests count allocations (no allocation per tick).
#[cfg(test)]
#[global_allocator]
static ALLOC: tandem_testkit::CountingAlloc = tandem_testkit::CountingAlloc;

use nalgebra::{Isometry3, SVector, Vector3};
use tandem_messages::protocol::STAGES;
use tandem_messages::{Command, MissionPhase, PlantState, RobotState, MAX_ROBOTS, NO_COMMAND};
use tandem_missions::view::{grasp_of, robot_kinematics, set_grasp, set_object_pose};
use tandem_missions::{Mission, RobotModel};
use tandem_robots::uvms::integrate_vehicle;
use tandem_robots::uvms::VehiclePose;

/// Why the plant changed a command before integrating it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultKind {
    /// A non-finite value: the robot was held (zero velocity) instead.
    NonFinite,
    /// Faster than the joint velocity limits: the whole vector was scaled down.
    Saturated,
    /// No command for this tick: the robot was held.
    Missing,
}

/// A command the plant did not integrate as sent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fault {
    pub tick: u64,
    pub robot: usize,
    pub kind: FaultKind,
    /// For `Saturated`: the scale applied (< 1).
    pub scale: f64,
}

/// The world.
#[derive(Clone, Debug)]
pub struct Plant {
    models: Vec<RobotModel>,
    dt: f64,
    seabed_z: f64,
    state: PlantState,
    /// Per robot, its tool-to-object transform once grasped.
    tool_to_object: Vec<Option<Isometry3<f64>>>,
    faults: Vec<Fault>,
}

impl Plant {
    /// The world at the mission's initial state.
    pub fn new(mission: &Mission) -> Self {
        let mut state = PlantState {
            robot_count: mission.robots.len() as u32,
            ..PlantState::default()
        };
        for (i, r) in mission.robots.iter().enumerate() {
            let s = &mut state.robots[i];
            s.q = r.q0.into();
            if let Some(v) = r.vehicle0 {
                s.vehicle = v.eta();
                s.has_vehicle = 1;
                s.altitude = v.position.z - mission.world.seabed_z;
            }
        }
        if let Some(o) = &mission.world.object {
            set_object_pose(&mut state.object, &o.pose);
        }
        let mut plant = Self {
            models: mission.robots.iter().map(|r| r.model).collect(),
            dt: mission.dt,
            seabed_z: mission.world.seabed_z,
            state,
            tool_to_object: vec![None; mission.robots.len()],
            faults: Vec::with_capacity(2 * mission.robots.len()),
        };
        plant.track_limits();
        plant
    }

    /// Keeps the run's largest joint-limit violation in the state.
    fn track_limits(&mut self) {
        track_limits(&self.models, &mut self.state);
    }

    /// The state of the current tick.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// The faults of the last step.
    pub fn faults(&self) -> &[Fault] {
        &self.faults
    }

    /// The end of a run: one more step with every robot held (zero velocity), so that the
    /// last state says the robots are at rest. No faults (nothing is missing: the run is
    /// over).
    pub fn rest(&mut self) {
        let held = [None; MAX_ROBOTS];
        self.step(&held[..self.models.len()]);
        self.faults.clear();
    }

    /// Follows the mission phase: at the grasp, every robot stores its tool-to-object
    /// transform (the same formula the controllers use, on the same state).
    pub fn follow(&mut self, phase: &MissionPhase) {
        self.state.phase = *phase;
        if phase.grasped == 0 || self.state.object.attached != 0 {
            return;
        }
        let object = tandem_missions::view::object_pose(&self.state.object);
        for (i, model) in self.models.iter().enumerate() {
            let tool = robot_kinematics::<13>(model, &self.state.robots[i], 0).tool;
            let grasp = tool.inverse() * object;
            set_grasp(&mut self.state.object, i, &grasp);
            self.tool_to_object[i] = Some(grasp);
        }
        self.state.object.attached = 1;
    }

    /// The world as a dead plant left it: `state` is its last published state, which
    /// carries everything (joints, vehicles, the grasp, the running maxima).
    pub fn resume(mission: &Mission, state: &PlantState) -> Self {
        let mut plant = Self::new(mission);
        plant.restore(state);
        plant
    }

    /// Continues from `state` (see [`Plant::resume`]).
    pub fn restore(&mut self, state: &PlantState) {
        self.state = *state;
        for (i, slot) in self.tool_to_object.iter_mut().enumerate() {
            *slot = (state.object.attached != 0).then(|| grasp_of(&state.object, i));
        }
    }

    /// Integrates one tick. `commands[i]` is robot `i`'s command, or `None` to hold it.
    /// A non-finite command is never integrated; a too fast one is scaled to the limits.
    pub fn step(&mut self, commands: &[Option<Command>]) {
        self.faults.clear();
        let tick = self.state.header.tick;
        for (i, model) in self.models.iter().enumerate() {
            let a = vet(
                model,
                commands.get(i).copied().flatten(),
                tick,
                i,
                &mut self.faults,
            );
            self.state.command_tick[i] = a.command_tick;
            let s = &mut self.state.robots[i];
            s.held = u8::from(a.held);
            let q = SVector::<f64, 7>::from(s.q) + a.qdot * self.dt;
            s.q = q.into();
            s.qdot = a.qdot.into();
            if s.has_vehicle != 0 {
                let pose = VehiclePose::from_eta(s.vehicle);
                let v = Vector3::new(a.vehicle[0], a.vehicle[1], a.vehicle[2]);
                let w = Vector3::new(a.vehicle[3], a.vehicle[4], a.vehicle[5]);
                let next = integrate_vehicle(&pose, &v, &w, self.dt);
                s.vehicle = next.eta();
                s.vehicle_velocity = a.vehicle.into();
                s.altitude = next.position.z - self.seabed_z;
            }
        }
        self.state.header.tick = tick + 1;
        self.state.time_s = (tick + 1) as f64 * self.dt;
        self.update_object();
        self.track_limits();
    }

    /// Object pose (implied by the first grasping robot) and grasp stress (largest gap
    /// between the poses the robots imply).
    fn update_object(&mut self) {
        if self.state.object.attached == 0 {
            return;
        }
        let (first, dist, angle) = implied(&self.models, &self.state, &self.tool_to_object);
        if let Some(f) = first {
            set_object_pose(&mut self.state.object, &f);
        }
        record_stress(&mut self.state, dist, angle);
    }

    /// Real time: writes the timing of the last step into the state (see [`PlantState`]).
    pub fn stamp_timing(
        &mut self,
        lateness_us: f64,
        command_latency_us: [f64; MAX_ROBOTS],
        stage_us: [[f64; STAGES]; MAX_ROBOTS],
    ) {
        self.state.lateness_us = lateness_us;
        self.state.command_latency_us = command_latency_us;
        self.state.stage_us = stage_us;
    }

    /// Robot `i`'s state.
    pub fn robot(&self, i: usize) -> &RobotState {
        &self.state.robots[i]
    }
}

/// One robot's command as the plant applies it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Applied {
    /// Joint velocities (rad/s).
    pub qdot: SVector<f64, 7>,
    /// Vehicle velocity `[v; w]` (UVMS).
    pub vehicle: SVector<f64, 6>,
    /// Whether the robot is held (no command, a non-finite one, or a hold).
    pub held: bool,
    /// The tick of the command ([`NO_COMMAND`] without one).
    pub command_tick: u64,
}

/// What every engine applies of robot `robot`'s `command` at `tick`: nothing (held) when
/// it is missing or not finite, scaled to the joint velocity limits when too fast; each
/// change a fault pushed on `faults`.
pub fn vet(
    model: &RobotModel,
    command: Option<Command>,
    tick: u64,
    robot: usize,
    faults: &mut Vec<Fault>,
) -> Applied {
    let fault = |kind, scale| Fault {
        tick,
        robot,
        kind,
        scale,
    };
    let Some(c) = command else {
        faults.push(fault(FaultKind::Missing, 0.0));
        return Applied {
            qdot: SVector::zeros(),
            vehicle: SVector::zeros(),
            held: true,
            command_tick: NO_COMMAND,
        };
    };
    let (mut qdot, mut vehicle) = (
        SVector::<f64, 7>::from(c.qdot),
        SVector::<f64, 6>::from(c.vehicle),
    );
    let mut held = c.hold != 0;
    if qdot.iter().chain(vehicle.iter()).any(|v| !v.is_finite()) {
        faults.push(fault(FaultKind::NonFinite, 0.0));
        qdot.fill(0.0);
        vehicle.fill(0.0);
        held = true;
    }
    if let Some(limit) = model.joint_velocity_limits() {
        let worst = qdot
            .iter()
            .zip(limit.iter())
            .map(|(v, l)| v.abs() / l)
            .fold(0.0, f64::max);
        if worst > 1.0 {
            let scale = 1.0 / worst;
            qdot *= scale;
            vehicle *= scale;
            faults.push(fault(FaultKind::Saturated, scale));
        }
    }
    Applied {
        qdot,
        vehicle,
        held,
        command_tick: c.header.tick,
    }
}

/// The object poses the grasping robots imply (tool pose times grasp): the first one, and
/// the largest distance (m) and angle (rad) of any other from it (the grasp stress).
pub fn implied(
    models: &[RobotModel],
    state: &PlantState,
    grasps: &[Option<Isometry3<f64>>],
) -> (Option<Isometry3<f64>>, f64, f64) {
    let mut first: Option<Isometry3<f64>> = None;
    let (mut dist, mut angle) = (0.0f64, 0.0f64);
    for (i, model) in models.iter().enumerate() {
        let Some(t_to) = grasps[i] else {
            continue;
        };
        let pose = robot_kinematics::<13>(model, &state.robots[i], 0).tool * t_to;
        match &first {
            None => first = Some(pose),
            Some(f) => {
                dist = dist.max((pose.translation.vector - f.translation.vector).norm());
                angle = angle.max(pose.rotation.angle_to(&f.rotation));
            }
        }
    }
    (first, dist, angle)
}

/// This tick's grasp stress, and the run's largest, into the state.
pub fn record_stress(state: &mut PlantState, dist: f64, angle: f64) {
    state.object.stress_position_m = dist;
    state.object.stress_angle_rad = angle;
    state.max_stress_position_m = state.max_stress_position_m.max(dist);
    state.max_stress_angle_rad = state.max_stress_angle_rad.max(angle);
}

/// The run's largest joint-limit violation, kept in the state.
pub fn track_limits(models: &[RobotModel], state: &mut PlantState) {
    for (i, model) in models.iter().enumerate() {
        let (qmin, qmax) = model.joint_limits();
        for j in 0..7 {
            let q = state.robots[i].q[j];
            state.max_joint_limit_violation_rad = state
                .max_joint_limit_violation_rad
                .max(qmin[j] - q)
                .max(q - qmax[j]);
        }
    }
}
