//! The tasks of the library evaluated on recorded states: a robot's view at every state,
//! and a task's level (activation, Jacobian, reference) or outcome on it.

use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use tandem_messages::PlantState;
use tandem_missions::view::object_pose;
use tandem_missions::{Mission, Task, View};
use tandem_recording::Stamped;
use tandem_tpik::{Solver, SolverParams};

/// A solver that applies nothing and keeps the last level it was given: evaluating a task
/// of the library on it yields the task's own activation, Jacobian and reference.
pub(super) struct Probe {
    pub(super) activation: DVector<f64>,
    pub(super) jacobian: DMatrix<f64>,
    pub(super) reference: DVector<f64>,
}

impl<const N: usize> Solver<N> for Probe {
    fn with_params(_: SolverParams) -> Self {
        Probe {
            activation: DVector::zeros(0),
            jacobian: DMatrix::zeros(0, N),
            reference: DVector::zeros(0),
        }
    }

    fn reset(&mut self) {}

    fn level<const R: usize>(
        &mut self,
        activation: &SVector<f64, R>,
        jacobian: &SMatrix<f64, R, N>,
        reference: &SVector<f64, R>,
    ) -> bool {
        self.activation = DVector::from_column_slice(activation.as_slice());
        self.jacobian = DMatrix::from_column_slice(R, N, jacobian.as_slice());
        self.reference = DVector::from_column_slice(reference.as_slice());
        true
    }

    fn finish(&mut self) -> SVector<f64, N> {
        SVector::zeros()
    }
}

/// The level a task would apply at full activation (transition factor 1).
pub(super) fn probe<const N: usize>(task: &Task, view: &View<N>) -> Probe {
    let mut p = <Probe as Solver<N>>::with_params(SolverParams::default());
    task.apply(view, 1.0, &mut p);
    p
}

/// A robot's view at every recorded state (grasping the object at the first state that
/// has it attached, as the controllers do when the grasp action starts).
pub(super) fn views<const N: usize>(
    mission: &Mission,
    robot: usize,
    states: &[Stamped<PlantState>],
) -> Vec<View<N>> {
    let mut view = View::<N>::new(mission, &[robot]);
    let mut out = Vec::with_capacity(states.len());
    for s in states {
        view.update(&s.msg);
        if s.msg.object.attached == 1 && view.robots[0].tool_to_object.is_none() {
            view.grasp(&object_pose(&s.msg.object));
            view.update(&s.msg);
        } else if s.msg.object.attached == 0 {
            view.robots[0].tool_to_object = None;
            view.robots[0].object = None;
        }
        out.push(view.clone());
    }
    out
}

/// What a task computes on a view (its error, at no activation).
pub(super) fn outcome<const N: usize>(task: &Task, view: &View<N>) -> tandem_missions::Outcome {
    let mut p = <Probe as Solver<N>>::with_params(SolverParams::default());
    task.apply(view, 0.0, &mut p)
}
