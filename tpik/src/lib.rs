//! iCAT task-priority inverse kinematics.
//!
//! The solver of Simetti and Casalino's iCAT framework: activation bell functions, the
//! regularized pseudo-inverse, the priority-level update, the minimum-velocity level, and
//! action transitions over a unified task list. Pure math: no I/O, no allocation in the
//! fixed-size solve.
//!
//! ```
//! use nalgebra::{SMatrix, SVector, Vector1};
//! use tandem_tpik::{SolverParams, Stack};
//!
//! // Two joints, one task: x = q1 + q2 should move at 0.5.
//! let mut stack = Stack::<nalgebra::Const<2>>::new(SolverParams::default());
//! let j = SMatrix::<f64, 1, 2>::new(1.0, 1.0);
//! stack.apply(&Vector1::new(1.0), &j, &Vector1::new(0.5));
//! let ydot = stack.finish();
//! assert!(((j * ydot)[0] - 0.5).abs() < 1e-3);
//! ```
#![warn(missing_docs)]

pub mod bell;
pub mod eigen;
pub mod jacobi;
pub mod naive;
pub mod pinv;
pub mod stack;
pub mod transition;

pub use pinv::regularized_pinv_sym;
pub use stack::{LevelReport, Solver, Stack};
pub use transition::{transition_factor, ActionTransition, TaskSet, TransitionShape};

/// Parameters of the regularized pseudo-inverses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverParams {
    /// Largest damping added to a singular value at zero.
    pub lambda: f64,
    /// Singular values above this are not damped.
    pub threshold: f64,
    /// Weight of the projector term that keeps higher levels' null space.
    pub eta: f64,
}

impl Default for SolverParams {
    /// The reference values: lambda 1e-4, threshold 0.01, eta 10.
    fn default() -> Self {
        Self {
            lambda: 1e-4,
            threshold: 0.01,
            eta: 10.0,
        }
    }
}
