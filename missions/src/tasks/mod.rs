//! The task library. Each task turns the [`View`](crate::View) into one priority level
//! (activation, Jacobian, reference) and applies it to the solver, and reports how it is
//! doing.
//!
//! Twists are `[w; v]`, in world axes. The UVMS columns are `[qdot; v; w]` with `v`, `w` in
//! the vehicle frame, so vehicle rows carry `wRv`.
//!
//! Files in dependency order: `level` (the outcome and the step every task shares),
//! `pose`, `vehicle`, `arm`, `cooperation`, `projector`, then `apply`, which dispatches on
//! the kind. The task types themselves are in `crate::model`, re-exported here.

mod apply;
mod arm;
mod cooperation;
mod level;
mod pose;
mod projector;
mod vehicle;

pub use crate::model::{HeadingTarget, Kind, PosePart, Task, Tolerance};
pub use cooperation::{apply_cooperative_velocity, object_twist};
pub use level::{saturate_in, Outcome, Twist};
pub use projector::{cooperation_projector, object_projector, realizable_projector, PROJECTOR_EPS};
pub use vehicle::heading_jacobian;
