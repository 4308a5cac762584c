//! The MuJoCo world (feature `mujoco`): the mission's Pandas, table and object stepped by
//! MuJoCo 3.17.0. Commands go to the joint servos (integrated-velocity actuators); the
//! state is the measured joint positions and velocities; the grasp is one weld per arm,
//! switched on at the grasp tick; the welds' forces give the internal wrench on the object
//! ([`crate::force`]). The state carries MuJoCo's whole state (a checkpoint to resume from
//! bit for bit). docs/PHYSICS.md has the model and its numbers.

pub mod mjcf;
mod read;
pub mod urdf;

use std::fmt;
use std::sync::Mutex;

use mujoco_rs::mujoco_c::mjtState;
use mujoco_rs::prelude::{MjData, MjModel};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use tandem_messages::force::PHYSICS_VALUES;
use tandem_messages::protocol::STAGES;
use tandem_messages::{Command, MissionPhase, PlantState, MAX_ROBOTS};
use tandem_missions::view::{grasp_of, robot_kinematics, set_grasp, set_object_pose};
use tandem_missions::{Mission, RobotModel};

use crate::force::{internal, Wrench};
use crate::world::{World, WorldError};
use crate::{implied, record_stress, track_limits, vet, Fault};
use read::Ids;

/// What a checkpoint holds of MuJoCo's state: everything a step reads that the model does
/// not fix (the weld poses of the grasp are in the state's grasp transforms).
const SPEC: u32 = mjtState::mjSTATE_TIME as u32
    | mjtState::mjSTATE_QPOS as u32
    | mjtState::mjSTATE_QVEL as u32
    | mjtState::mjSTATE_ACT as u32
    | mjtState::mjSTATE_WARMSTART as u32
    | mjtState::mjSTATE_CTRL as u32
    | mjtState::mjSTATE_EQ_ACTIVE as u32;

/// The world, on MuJoCo.
pub struct MujocoWorld {
    data: MjData<Box<MjModel>>,
    ids: Ids,
    models: Vec<RobotModel>,
    substeps: usize,
    dt: f64,
    state: PlantState,
    tool_to_object: [Option<Isometry3<f64>>; MAX_ROBOTS],
    faults: Vec<Fault>,
    /// The welds' wrenches of the last step (a buffer: no allocation per tick).
    wrenches: [Wrench; MAX_ROBOTS],
}

impl fmt::Debug for MujocoWorld {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("MujocoWorld")
            .field("tick", &self.state.header.tick)
            .field("substeps", &self.substeps)
            .finish_non_exhaustive()
    }
}

impl MujocoWorld {
    /// The world of `mission` at its initial state: the vendored Panda, the MJCF of
    /// [`mjcf::world`], MuJoCo's compile. A model MuJoCo refuses is an error.
    pub fn new(mission: &Mission) -> Result<Self, WorldError> {
        let dir = mjcf::panda_dir();
        let urdf = urdf::Urdf::load(&dir.join("urdf/panda.urdf"), mjcf::PACKAGE, dir)?;
        Self::from_mjcf(mission, &mjcf::world(mission, &urdf))
    }

    /// [`MujocoWorld::new`] on a given MJCF text.
    pub fn from_mjcf(mission: &Mission, xml: &str) -> Result<Self, WorldError> {
        let model = compiled(xml).map_err(|message| WorldError::Model {
            mission: mission.name.clone(),
            message,
        })?;
        let ids = Ids::find(&model, mission).map_err(|message| WorldError::Model {
            mission: mission.name.clone(),
            message,
        })?;
        let mut data = MjData::new(Box::new(model));
        let mut state = PlantState {
            robot_count: mission.robots.len() as u32,
            ..PlantState::default()
        };
        for (i, r) in mission.robots.iter().enumerate() {
            state.robots[i].q = r.q0.into();
            for j in 0..7 {
                data.qpos_mut()[ids.qpos[i] + j] = r.q0[j];
                data.act_mut()[ids.act[i] + j] = r.q0[j];
            }
        }
        data.forward();
        let (substeps, _) = mjcf::substeps(mission.dt);
        let mut world = Self {
            data,
            ids,
            models: mission.robots.iter().map(|r| r.model).collect(),
            substeps,
            dt: mission.dt,
            state,
            tool_to_object: [None; MAX_ROBOTS],
            faults: Vec::with_capacity(2 * mission.robots.len()),
            wrenches: [Wrench::default(); MAX_ROBOTS],
        };
        world.read_object();
        track_limits(&world.models, &mut world.state);
        world.snapshot()?;
        Ok(world)
    }

    /// The pose of arm `i`'s tool body in MuJoCo (after the last step).
    pub fn tool_pose(&self, i: usize) -> Isometry3<f64> {
        self.body_pose(self.ids.tool[i])
    }

    fn body_pose(&self, b: usize) -> Isometry3<f64> {
        let p = self.data.xpos()[b];
        let q = self.data.xquat()[b];
        Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3])),
        )
    }

    /// MuJoCo's state into the plant state.
    fn snapshot(&mut self) -> Result<(), WorldError> {
        let n = self.data.model().state_size(SPEC);
        if n > PHYSICS_VALUES {
            return Err(WorldError::Checkpoint {
                tick: self.state.header.tick,
                message: format!(
                    "MuJoCo's state has {n} values, a checkpoint holds {PHYSICS_VALUES}"
                ),
            });
        }
        let buf = &mut self.state.physics.buffer()[..n];
        self.data.read_state_into(SPEC, buf);
        self.state.physics.set_len(SPEC, n);
        Ok(())
    }

    /// The object's pose from MuJoCo into the state.
    fn read_object(&mut self) {
        let Some(b) = self.ids.object_body else {
            return;
        };
        let pose = self.body_pose(b);
        set_object_pose(&mut self.state.object, &pose);
    }

    /// Arm `i`'s weld holds the object where `grasp` (tool to object) says.
    fn set_weld(&mut self, i: usize, grasp: &Isometry3<f64>) {
        let e = self.ids.grasp[i];
        let t = grasp.translation.vector;
        let r = grasp.rotation;
        // SAFETY: eq_data's relative pose of a weld may change between steps (MuJoCo's
        // documented run-time changes); sizes and indexes are untouched.
        let model = unsafe { self.data.model_mut() };
        // SAFETY: `e` is an equality of this model (Ids::find checked it).
        let d = &mut unsafe { model.eq_data_mut() }[e];
        d[..3].fill(0.0);
        d[3..6].copy_from_slice(&[t.x, t.y, t.z]);
        d[6..10].copy_from_slice(&[r.w, r.i, r.j, r.k]);
    }

    /// Each arm's weld wrench on the object (about its centre, world axes) of the last
    /// step, and the internal force and torque they make.
    fn record_forces(&mut self) {
        let n = self.models.len();
        read::weld_wrenches(&self.data, &self.ids, &mut self.wrenches[..n]);
        let (f, t) = internal(&self.wrenches[..n]);
        self.state.grasp_force.record(f, t);
    }
}

/// The compiled models of this process, by MJCF text: `tandem replay` builds a plant per
/// step, and MuJoCo's compile (meshes and all) would be most of its time.
static MODELS: Mutex<Vec<(String, MjModel)>> = Mutex::new(Vec::new());

/// A copy of the model of `xml`, compiled once per process.
fn compiled(xml: &str) -> Result<MjModel, String> {
    let mut cache = MODELS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, m)) = cache.iter().find(|(x, _)| x == xml) {
        return Ok(m.clone());
    }
    let model = MjModel::from_xml_string(xml).map_err(|e| e.to_string())?;
    let copy = model.clone();
    cache.push((xml.to_string(), model));
    Ok(copy)
}

impl World for MujocoWorld {
    fn state(&self) -> &PlantState {
        &self.state
    }

    fn faults(&self) -> &[Fault] {
        &self.faults
    }

    /// At the grasp: each arm's tool-to-object transform (the same formula the
    /// controllers use, on the same state), its weld on at that pose, the stand off.
    fn follow(&mut self, phase: &MissionPhase) {
        self.state.phase = *phase;
        if phase.grasped == 0 || self.state.object.attached != 0 {
            return;
        }
        let object = tandem_missions::view::object_pose(&self.state.object);
        for i in 0..self.models.len() {
            let tool = robot_kinematics::<13>(&self.models[i], &self.state.robots[i], 0).tool;
            set_grasp(&mut self.state.object, i, &(tool.inverse() * object));
            // The weld from the stored transform: a resumed plant sets the same bits.
            let grasp = grasp_of(&self.state.object, i);
            self.set_weld(i, &grasp);
            self.tool_to_object[i] = Some(grasp);
            self.data.eq_active_mut()[self.ids.grasp[i]] = true;
        }
        if let Some(s) = self.ids.stand {
            self.data.eq_active_mut()[s] = false;
        }
        self.state.object.attached = 1;
    }

    fn step(&mut self, commands: &[Option<Command>]) {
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
            self.state.robots[i].held = u8::from(a.held);
            let ctrl = self.data.ctrl_mut();
            for j in 0..7 {
                ctrl[self.ids.act[i] + j] = a.qdot[j];
            }
        }
        for _ in 0..self.substeps {
            self.data.step();
        }
        // The forces are those of the last step (its constraint rows, its object frame);
        // then the positions are brought to the state just stepped to (mj_step leaves
        // them at the step's start; the next step recomputes them anyway).
        if self.state.object.attached != 0 {
            self.record_forces();
        }
        self.data.kinematics();
        for i in 0..self.models.len() {
            let s = &mut self.state.robots[i];
            for j in 0..7 {
                s.q[j] = self.data.qpos()[self.ids.qpos[i] + j];
                s.qdot[j] = self.data.qvel()[self.ids.dof[i] + j];
            }
        }
        self.state.header.tick = tick + 1;
        self.state.time_s = (tick + 1) as f64 * self.dt;
        self.read_object();
        if self.state.object.attached != 0 {
            let (_, dist, angle) = implied(&self.models, &self.state, &self.tool_to_object);
            record_stress(&mut self.state, dist, angle);
        }
        track_limits(&self.models, &mut self.state);
        // The state's size was checked at the start: this cannot fail.
        let _ = self.snapshot();
    }

    fn rest(&mut self) {
        let held = [None; MAX_ROBOTS];
        let n = self.models.len();
        self.step(&held[..n]);
        self.faults.clear();
    }

    fn restore(&mut self, state: &PlantState) -> Result<(), WorldError> {
        let want = self.data.model().state_size(SPEC);
        let p = &state.physics;
        if p.spec != SPEC || p.len as usize != want {
            return Err(WorldError::Checkpoint {
                tick: state.header.tick,
                message: format!(
                    "holds {} values of layout {:#x}, this world's MuJoCo state is {want} of {SPEC:#x}",
                    p.len, p.spec
                ),
            });
        }
        self.data
            .set_state(p.as_slice(), SPEC)
            .map_err(|e| WorldError::Checkpoint {
                tick: state.header.tick,
                message: e.to_string(),
            })?;
        self.state = *state;
        self.tool_to_object = [None; MAX_ROBOTS];
        if state.object.attached != 0 {
            for i in 0..self.models.len() {
                let grasp = grasp_of(&state.object, i);
                self.set_weld(i, &grasp);
                self.tool_to_object[i] = Some(grasp);
            }
        }
        Ok(())
    }

    fn stamp_timing(
        &mut self,
        lateness_us: f64,
        command_latency_us: [f64; MAX_ROBOTS],
        stage_us: [[f64; STAGES]; MAX_ROBOTS],
    ) {
        self.state.lateness_us = lateness_us;
        self.state.command_latency_us = command_latency_us;
        self.state.stage_us = stage_us;
    }
}
