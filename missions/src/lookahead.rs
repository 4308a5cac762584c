//! The course scheme's phase timing.
//!
//! The course code checks an action's end condition on the state a tick starts from and
//! switches in that same tick. Our phase of tick `k` follows the outcomes of tick `k - 1`
//! (so every process agrees on it without another round trip), which alone would switch
//! one tick after the course. Under the course scheme a controller therefore reports, as
//! each task's `reached`, whether it holds in the state its command leads to:
//! `q + dt qdot`, the plant's own Euler step, so the phase of tick `k + 1` is decided on
//! the state of tick `k + 1`, as in the course.

use nalgebra::{Const, SVector};
use tandem_messages::PlantState;
use tandem_tpik::{Solver, Stack};

use crate::model::{Mission, Scheme, Task};
use crate::tasks::Outcome;
use crate::view::View;

/// The state a controller's command leads to, and its tasks evaluated there (course
/// scheme only). Allocates once, when built.
#[derive(Clone, Debug)]
pub struct Lookahead<const N: usize> {
    view: View<N>,
    state: PlantState,
    stack: Stack<Const<N>>,
    dt: f64,
}

impl<const N: usize> Lookahead<N>
where
    Stack<Const<N>>: Solver<N>,
{
    /// For a controller of `robots` in `mission`: `Some` under the course scheme only.
    pub fn for_mission(mission: &Mission, robots: &[usize]) -> Option<Self> {
        (mission.coordination.scheme == Scheme::Course).then(|| Self {
            view: View::new(mission, robots),
            state: PlantState::default(),
            stack: Solver::with_params(mission.solver),
            dt: mission.dt,
        })
    }

    /// Replaces `outcomes[k].reached` of `tasks[k]` by whether it holds after the step of
    /// `ydot` from `view`'s joints (the arms only: a vehicle is not stepped).
    pub fn predict(
        &mut self,
        view: &View<N>,
        ydot: &SVector<f64, N>,
        tasks: &[(usize, Task)],
        outcomes: &mut [Outcome],
    ) {
        for (rv, next) in view.robots.iter().zip(self.view.robots.iter_mut()) {
            // The plant's arithmetic: q + qdot dt, on the same numbers.
            let q = rv.q + ydot.fixed_rows::<7>(rv.offset) * self.dt;
            self.state.robots[rv.robot].q = q.into();
            next.tool_to_object = rv.tool_to_object;
        }
        self.view.update(&self.state);
        for ((_, task), out) in tasks.iter().zip(outcomes.iter_mut()) {
            // Factor 0: evaluated, nothing applied to the stack.
            out.reached = task.apply(&self.view, 0.0, &mut self.stack).reached;
        }
    }
}
