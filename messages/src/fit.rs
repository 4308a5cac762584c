//! Whether a payload's indexes fit the run: a robot, controller, action or task index out
//! of range (from a broken process of the run, or garbage across a bridge) is found here,
//! and the runtime drops the message before any process indexes an array with it.
//! Floats are not judged here: each process treats a non-finite value where it uses it
//! (the plant holds a robot whose command is not finite).

use std::fmt;

use crate::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, Header, LoggerProgress, MissionPhase,
    PlantState, PlantTiming, ProcessEvent, MAX_TASKS,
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
    /// The newest tick of the run: two past the mission's `max_ticks` (the plant's state at
    /// its stop and the phase that answers it, `Mission::last_tick`).
    pub ticks: u64,
}

/// A field whose value does not fit the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Misfit {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: u64,
    /// What it must stay within.
    pub limit: Limit,
}

/// What a field must stay within.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// An index below the run's size, or a count at most a payload's capacity.
    Size(usize),
    /// A tick at most the run's last.
    LastTick(u64),
    /// A sender's epoch (its start, in ns of the wall clock) at most
    /// [`EPOCH_AHEAD`] after the receiver's clock, then `now_ns`.
    Clock {
        /// The receiver's wall clock (ns since 1970).
        now_ns: u64,
    },
}

impl fmt::Display for Misfit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (field, value) = (self.field, self.value);
        match self.limit {
            Limit::Size(n) => write!(f, "{field} is {value}, the run has {n}"),
            Limit::LastTick(t) => write!(f, "{field} is {value}, the run's last tick is {t}"),
            Limit::Clock { now_ns } => write!(
                f,
                "{field} is {value} ns, more than {} s after this host's clock ({now_ns} ns): \
                 no process of the run started then",
                EPOCH_AHEAD.as_secs()
            ),
        }
    }
}

/// How far a sender's epoch may be ahead of the receiver's wall clock: the clocks of the
/// hosts of a deployment may differ by this much. A later epoch cannot be a real start,
/// and, being the newest, it would lock the real sender out (`NewestEpoch`).
pub const EPOCH_AHEAD: std::time::Duration = std::time::Duration::from_secs(60);

/// Ok when a message's header can be right in a run of `sizes` received at `now_ns` of
/// the wall clock: its tick at most the run's last, its epoch not beyond [`EPOCH_AHEAD`].
pub fn header_fits(h: &Header, sizes: &Sizes, now_ns: u64) -> Result<(), Misfit> {
    if h.tick > sizes.ticks {
        return Err(Misfit {
            field: "tick",
            value: h.tick,
            limit: Limit::LastTick(sizes.ticks),
        });
    }
    let ahead = EPOCH_AHEAD.as_nanos() as u64;
    if h.epoch > now_ns.saturating_add(ahead) {
        return Err(Misfit {
            field: "epoch",
            value: h.epoch,
            limit: Limit::Clock { now_ns },
        });
    }
    Ok(())
}

/// `value` is an index below `bound`.
fn index(field: &'static str, value: u32, bound: usize) -> Result<(), Misfit> {
    if (value as usize) < bound {
        return Ok(());
    }
    Err(Misfit {
        field,
        value: value.into(),
        limit: Limit::Size(bound),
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
                limit: Limit::Size(s.robots),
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
                limit: Limit::Size(MAX_TASKS),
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
        ticks: 12_750,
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

    #[test]
    fn a_tick_past_the_runs_last_or_an_epoch_from_the_future_cannot_be_right() {
        let now = 1_766_000_000 * 1_000_000_000_u64;
        let mut h = Header {
            tick: 12_750,
            epoch: now - 5_000_000_000,
            ..Header::default()
        };
        assert_eq!(header_fits(&h, &RUN, now), Ok(()));
        h.epoch = now + EPOCH_AHEAD.as_nanos() as u64;
        assert_eq!(
            header_fits(&h, &RUN, now),
            Ok(()),
            "a clock behind by the limit"
        );
        h.epoch = 1;
        assert_eq!(
            header_fits(&h, &RUN, now),
            Ok(()),
            "the in-process run's epoch"
        );
        h.epoch = u64::MAX;
        let e = header_fits(&h, &RUN, now).unwrap_err();
        assert_eq!(e.field, "epoch");
        assert!(e.to_string().contains("more than 60 s after"), "{e}");
        h.epoch = now;
        h.tick = 12_751;
        let e = header_fits(&h, &RUN, now).unwrap_err();
        assert_eq!(e.to_string(), "tick is 12751, the run's last tick is 12750");
        h.tick = u64::MAX;
        assert_eq!(header_fits(&h, &RUN, u64::MAX).unwrap_err().field, "tick");
    }
}
