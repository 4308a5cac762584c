//! Kinematic models of the tandem robots: the Franka Panda, the Robust 7-DOF arm and the
//! underwater vehicle-manipulator system (UVMS) built on it.
//!
//! Pure math: no I/O and no heap allocation; every function works on fixed-size
//! [`nalgebra`] types.
//!
//! # Conventions (used everywhere in this crate)
//!
//! * Twists and Jacobian rows are `[w; v]`: rows `0..3` are the angular velocity of the
//!   frame, rows `3..6` the linear velocity of the frame origin, both expressed in the axes
//!   of the frame the function names (arm base or world).
//! * Jacobian columns are the control variables (joint rates, then vehicle velocities).
//! * A pose `aTb` ([`nalgebra::Isometry3`]) maps coordinates in frame `b` to frame `a`;
//!   its translation is the origin of `b` in `a`.
//!
//! ```
//! use nalgebra::SVector;
//! use tandem_robots::panda::{Panda, PandaFrame, PANDA_START_Q};
//!
//! let panda = Panda::default();
//! let q = SVector::<f64, 7>::from(PANDA_START_Q);
//! let (pose, jac) = panda.jacobian(&q, PandaFrame::Tool);
//! assert!((pose.translation.vector - panda.pose(&q, PandaFrame::Tool).translation.vector).norm() < 1e-12);
//! assert_eq!(jac.ncols(), 7);
//! ```

#![warn(missing_docs)]

pub mod frames;
pub mod model;
pub mod panda;
pub mod robust;
pub mod uvms;

use nalgebra::SMatrix;

/// Geometric Jacobian with `N` control variables: rows `[w; v]` (angular velocity, then
/// linear velocity of the frame origin), in the axes of the frame the producing function
/// names; columns are the control variables.
pub type Jacobian<const N: usize> = SMatrix<f64, 6, N>;

pub use panda::{Panda, PandaFrame, PANDA_DOF, PANDA_START_Q};
pub use robust::{RobustArm, ROBUST_START_Q};
pub use uvms::{Uvms, VehiclePose, UVMS_DOF};
