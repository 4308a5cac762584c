//! Reading the MuJoCo model and data: where each arm's joints, servos and weld are, and
//! the welds' wrenches on the object from the constraint rows.

use mujoco_rs::prelude::{MjData, MjModel, MjtConstraint, MjtObjBase};
use nalgebra::{Matrix3, Vector3};
use tandem_messages::MAX_ROBOTS;
use tandem_missions::Mission;

use crate::force::Wrench;
use crate::mujoco::mjcf;

/// Addresses in the model.
#[derive(Clone, Copy, Debug, Default)]
pub struct Ids {
    /// Per arm, the `qpos` and `qvel` address of joint 1 (the 7 follow) and its first servo.
    pub qpos: [usize; MAX_ROBOTS],
    pub dof: [usize; MAX_ROBOTS],
    pub act: [usize; MAX_ROBOTS],
    /// Per arm, its grasp weld and its tool body.
    pub grasp: [usize; MAX_ROBOTS],
    pub tool: [usize; MAX_ROBOTS],
    /// The object's body, its first dof, and the stand's weld (missions with an object).
    pub object_body: Option<usize>,
    pub object_dof: usize,
    pub stand: Option<usize>,
}

impl Ids {
    /// The addresses of `mission`'s world in `model`, or what is missing.
    pub fn find(model: &MjModel, mission: &Mission) -> Result<Self, String> {
        let id = |t: MjtObjBase, name: &str| {
            model
                .name_to_id(t, name)
                .ok_or_else(|| format!("no {t:?} `{name}` in the model"))
        };
        let mut ids = Ids::default();
        for i in 0..mission.robots.len() {
            ids.tool[i] = id(MjtObjBase::mjOBJ_BODY, &mjcf::tool_body(i))?;
            for j in 0..7 {
                let jnt = id(MjtObjBase::mjOBJ_JOINT, &mjcf::joint_name(i, j))?;
                let act = id(MjtObjBase::mjOBJ_ACTUATOR, &format!("a{i}_servo{}", j + 1))?;
                let (qpos, dof) = (
                    model.jnt_qposadr()[jnt] as usize,
                    model.jnt_dofadr()[jnt] as usize,
                );
                if j == 0 {
                    (ids.qpos[i], ids.dof[i], ids.act[i]) = (qpos, dof, act);
                } else if (qpos, dof, act) != (ids.qpos[i] + j, ids.dof[i] + j, ids.act[i] + j) {
                    return Err(format!("arm {i}: joint {} is not next to joint {j}", j + 1));
                }
            }
        }
        if mission.world.object.is_some() {
            ids.object_body = Some(id(MjtObjBase::mjOBJ_BODY, mjcf::OBJECT)?);
            let jnt = id(MjtObjBase::mjOBJ_JOINT, mjcf::OBJECT)?;
            ids.object_dof = model.jnt_dofadr()[jnt] as usize;
            ids.stand = Some(id(MjtObjBase::mjOBJ_EQUALITY, mjcf::STAND)?);
            for i in 0..mission.robots.len() {
                ids.grasp[i] = id(MjtObjBase::mjOBJ_EQUALITY, &mjcf::grasp_weld(i))?;
            }
        }
        if model.is_sparse() {
            return Err("the constraint Jacobian is sparse; the welds are read densely".into());
        }
        Ok(ids)
    }
}

/// Each arm's weld wrench on the object of the last step, about the object's centre (its
/// body origin) in world axes: the weld's constraint rows' force through their Jacobian
/// columns of the object's free joint (force in world axes, torque in the body's).
pub fn weld_wrenches(data: &MjData<Box<MjModel>>, ids: &Ids, out: &mut [Wrench]) {
    out.fill(Wrench::default());
    let Some(body) = ids.object_body else {
        return;
    };
    let nv = data.model().ffi().nv as usize;
    let jac = data.efc_j();
    // SAFETY: read after a step, which computed every constraint row of this data.
    let (kind, eq, force) = unsafe { (data.efc_type(), data.efc_id(), data.efc_force()) };
    let mut g = [[0.0f64; 6]; MAX_ROBOTS];
    for r in 0..force.len() {
        if kind[r] != MjtConstraint::mjCNSTR_EQUALITY {
            continue;
        }
        let Some(arm) = (0..out.len()).find(|&i| ids.grasp[i] as i32 == eq[r]) else {
            continue;
        };
        let row = &jac[r * nv + ids.object_dof..r * nv + ids.object_dof + 6];
        for k in 0..6 {
            g[arm][k] += row[k] * force[r];
        }
    }
    let m = data.xmat()[body];
    let rot = Matrix3::from_row_slice(&m);
    for (w, g) in out.iter_mut().zip(g.iter()) {
        w.force = Vector3::new(g[0], g[1], g[2]);
        w.torque = rot * Vector3::new(g[3], g[4], g[5]);
    }
}
