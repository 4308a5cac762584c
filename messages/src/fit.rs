//! Whether a payload's indexes fit the run: a robot, controller, action or task index out
//! of range (from a broken process of the run, or garbage across a bridge) is found here,
//! and the runtime drops the message before any process indexes an array with it.
//! Floats are not judged here: each process treats a non-finite value where it uses it
//! (the plant holds a robot whose command is not finite).

use std::fmt;

use crate::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, LoggerProgress, MissionPhase, PlantState,
    PlantTiming, ProcessEvent, MAX_TASKS,
};

/// The sizes of a run that the indexes of its messages must fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sizes {
    /// Robots of the mission.
    pub robots: usize,
    /// Controllers of the mission.
    pub controllers: usize,
    /// Actions of the mission.
    pub actions: usize,
    /// Tasks of the mission's unified list.
    pub tasks: usize,
}

/// A field whose value does not fit the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Misfit {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: u64,
    /// The run's size it must stay below (or, for a count, at most).
    pub bound: usize,
}

impl fmt::Display for Misfit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} is {}, the run has {}",
            self.field, self.value, self.bound
        )
    }
}

/// `value` is an index below `bound`.
fn index(field: &'static str, value: u32, bound: usize) -> Result<(), Misfit> {
    if (value as usize) < bound {
        return Ok(());
    }
    Err(Misfit {
        field,
        value: value.into(),
        bound,
    })
}

/// A payload whose indexes can be checked against a run's [`Sizes`].
pub trait Fits {
    /// Ok when every index of the payload is inside the run.
    fn fits(&self, _sizes: &Sizes) -> Result<(), Misfit> {
        Ok(())
    }
}

impl Fits for Command {
    fn fits(&self, s: &Sizes) -> Result<(), Misfit> {
        index("robot", self.robot, s.robots)
    }
}

impl Fits for CoopRequest {
    fn fits(&self, s: &Sizes) -> Result<(), Misfit> {
        index("robot", self.robot, s.robots)
    }
}

impl Fits for MissionPhase {
    fn fits(&self, s: &Sizes) -> Result<(), Misfit> {
        index("action", self.action, s.actions)?;
        index("previous", self.previous, s.actions)
    }
}

impl Fits for PlantState {
    fn fits(&self, s: &Sizes) -> Result<(), Misfit> {
        if self.robot_count as usize != s.robots {
            return Err(Misfit {
                field: "robot_count",
                value: self.robot_count.into(),
                bound: s.robots,
            });
        }
        self.phase.fits(s)
    }
}

impl Fits for ControllerStatus {
    fn fits(&self, s: &Sizes) -> Result<(), Misfit> {
        index("controller", self.controller, s.controllers)?;
        index("action", self.action, s.actions)?;
        // A count: at most as many tasks as the status holds.
        let Some(tasks) = self.tasks.get(..self.task_count as usize) else {
            return Err(Misfit {
                field: "task_count",
                value: self.task_count.into(),
                bound: MAX_TASKS,
            });
        };
        tasks
            .iter()
            .try_for_each(|t| index("tasks.task", t.task, s.tasks))
    }
}

impl Fits for CoopVelocity {}
impl Fits for ProcessEvent {}
impl Fits for PlantTiming {}
impl Fits for LoggerProgress {}

#[cfg(test)]
mod tests {
    use super::*;

    const RUN: Sizes = Sizes {
        robots: 2,
        controllers: 2,
        actions: 3,
        tasks: 10,
    };

    #[test]
    fn an_index_outside_the_run_is_named_with_the_runs_size() {
        let mut c = Command {
            robot: 1,
            ..Command::default()
        };
        assert_eq!(c.fits(&RUN), Ok(()));
        c.robot = u32::MAX;
        let e = c.fits(&RUN).unwrap_err();
        assert_eq!(e.to_string(), "robot is 4294967295, the run has 2");
        let p = MissionPhase {
            previous: 3,
            ..MissionPhase::default()
        };
        assert_eq!(p.fits(&RUN).unwrap_err().field, "previous");
        let mut s = PlantState {
            robot_count: 2,
            ..PlantState::default()
        };
        assert_eq!(s.fits(&RUN), Ok(()));
        s.phase.action = 7;
        assert_eq!(s.fits(&RUN).unwrap_err().field, "action");
        s.robot_count = 4;
        assert_eq!(s.fits(&RUN).unwrap_err().field, "robot_count");
    }

    #[test]
    fn a_status_fits_with_its_count_and_every_task_it_counts() {
        let mut st = ControllerStatus {
            task_count: 2,
            ..ControllerStatus::default()
        };
        st.tasks[1].task = 9;
        st.tasks[2].task = 99; // not counted
        assert_eq!(st.fits(&RUN), Ok(()));
        st.tasks[1].task = 10;
        assert_eq!(st.fits(&RUN).unwrap_err().field, "tasks.task");
        st.task_count = 33;
        assert_eq!(st.fits(&RUN).unwrap_err().field, "task_count");
        st.task_count = 0;
        st.controller = 2;
        assert_eq!(st.fits(&RUN).unwrap_err().field, "controller");
    }
}
