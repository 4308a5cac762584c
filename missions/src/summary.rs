//! The result of a run, computed from the last messages alone, so that the in-process
//! simulation and the distributed stack report it the same way.

use serde::{Deserialize, Serialize};
use tandem_messages::{ControllerStatus, MissionPhase, PlantState};

use crate::model::{Engine, Mission, Task, TaskKind};

/// One action of the run, as it happened.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ActionRecord {
    /// The action's name in the config.
    pub name: String,
    /// Simulated time it started (s).
    pub start_s: f64,
}

/// Final errors of one robot: those of its tool tasks in the latest action that has them.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RobotFinal {
    /// The robot's name.
    pub robot: String,
    /// The tool task the errors are of (none: the robot has none in any action that ran).
    pub task: Option<String>,
    /// Distance of the tool to that task's goal at the end (m).
    pub tool_position_error_m: Option<f64>,
    /// Angle between the tool and that task's goal orientation at the end (rad).
    pub tool_orientation_error_rad: Option<f64>,
}

/// Final errors of the run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Final {
    /// Per robot, in mission order.
    pub robots: Vec<RobotFinal>,
    /// Distance of the object to the goal of the latest object-motion task.
    pub object_position_error_m: Option<f64>,
}

/// Largest grasp stress seen.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct GraspStress {
    /// Largest distance between the object poses the arms imply (m).
    pub max_position_m: f64,
    /// Largest angle between them (rad).
    pub max_angle_rad: f64,
}

/// The internal force and torque on the held object over the run (a physics plant only):
/// the largest, and the 99th percentile of the ticks it was held (from the plant's
/// histogram, within 2.5 %: messages::force).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct GraspForceSummary {
    /// Largest internal force of an arm on the object (N).
    pub max_internal_n: f64,
    /// Its 99th percentile over the held ticks (N).
    pub p99_internal_n: f64,
    /// Largest internal torque (N m).
    pub max_internal_nm: f64,
    /// Its 99th percentile (N m).
    pub p99_internal_nm: f64,
}

impl GraspForceSummary {
    /// From the plant's running figures (None before the object was ever held).
    pub fn of(f: &tandem_messages::GraspForce) -> Option<Self> {
        Some(Self {
            max_internal_n: f.max_internal_n,
            p99_internal_n: f.histogram_n.quantile(0.99)?,
            max_internal_nm: f.max_internal_nm,
            p99_internal_nm: f.histogram_nm.quantile(0.99)?,
        })
    }
}

/// The keys of a summary that a lockstep launch must reproduce from `tandem sim` exactly
/// (the rest, such as timing, is the launch's own).
pub const DETERMINISTIC_KEYS: [&str; 7] = [
    "ticks",
    "actions",
    "final",
    "grasp_stress",
    "grasp_force",
    "completed",
    "max_joint_limit_violation_rad",
];

/// The summary of a run (`tandem sim --summary-json`, `summary.json` of a launch).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    /// The mission's name.
    pub mission: String,
    /// Whether the last action's condition held before the time limit.
    pub completed: bool,
    /// Simulated time at the end (s).
    pub sim_time_s: f64,
    /// Ticks run.
    pub ticks: u64,
    /// The actions in the order they ran.
    pub actions: Vec<ActionRecord>,
    /// Errors at the end.
    #[serde(rename = "final")]
    pub final_: Final,
    /// Largest joint-limit violation of the run (rad; 0 when never violated).
    pub max_joint_limit_violation_rad: f64,
    /// Missions with a grasp: the largest grasp stress of the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasp_stress: Option<GraspStress>,
    /// Missions with a grasp on a physics plant (MuJoCo): the internal force on the object.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp_force: Option<GraspForceSummary>,
}

impl Summary {
    /// The summary from the plant's last state, the last phase and each controller's last
    /// status (any order).
    pub fn from_messages(
        mission: &Mission,
        state: &PlantState,
        phase: &MissionPhase,
        statuses: &[ControllerStatus],
    ) -> Self {
        let m = mission;
        let task_status = |t: usize| {
            statuses
                .iter()
                .flat_map(|s| s.tasks[..s.task_count as usize].iter())
                .find(|x| x.task as usize == t && x.was_active != 0)
        };
        // The task of the latest action that has one matching `pred`.
        let latest = |pred: &dyn Fn(&Task) -> bool| -> Option<usize> {
            m.actions.iter().rev().find_map(|a| {
                (0..m.tasks.len()).find(|&t| a.tasks.contains(t) && pred(&m.tasks[t]))
            })
        };
        let robots = m
            .robots
            .iter()
            .enumerate()
            .map(|(r, robot)| {
                let of = |kinds: [TaskKind; 2]| {
                    latest(&|t| t.robot == r && kinds.contains(&t.kind_name))
                };
                let position = of([TaskKind::ToolPose, TaskKind::ToolPosition]);
                let orientation = of([TaskKind::ToolPose, TaskKind::ToolOrientation]);
                RobotFinal {
                    robot: robot.name.clone(),
                    task: position.or(orientation).map(|t| m.tasks[t].name.clone()),
                    tool_position_error_m: position
                        .and_then(task_status)
                        .map(|s| s.last_active_error),
                    tool_orientation_error_rad: orientation
                        .and_then(task_status)
                        .map(|s| s.last_active_angle_error),
                }
            })
            .collect();
        let object_task = latest(&|t| t.kind_name == TaskKind::ObjectMotion);
        let actions = m
            .actions
            .iter()
            .zip(phase.action_start_ticks.iter())
            .filter(|(_, &start)| start != u64::MAX)
            .map(|(a, &start)| ActionRecord {
                name: a.name.clone(),
                start_s: start as f64 * m.dt,
            })
            .collect();
        Summary {
            mission: m.name.clone(),
            completed: phase.completed != 0,
            sim_time_s: state.time_s,
            ticks: state.header.tick,
            actions,
            final_: Final {
                robots,
                object_position_error_m: object_task
                    .and_then(task_status)
                    .map(|s| s.last_active_error),
            },
            max_joint_limit_violation_rad: state.max_joint_limit_violation_rad.max(0.0),
            grasp_stress: m.actions.iter().any(|a| a.grasp).then_some(GraspStress {
                max_position_m: state.max_stress_position_m,
                max_angle_rad: state.max_stress_angle_rad,
            }),
            grasp_force: (m.plant.engine == Engine::Mujoco && m.actions.iter().any(|a| a.grasp))
                .then(|| GraspForceSummary::of(&state.grasp_force))
                .flatten(),
        }
    }
}
