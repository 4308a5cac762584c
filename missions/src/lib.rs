//! Missions of tandem: the TOML config schema, the task library, and the mission phases.
//!
//! A mission file names its robots, its world (table, seabed, nodule, object), named goal
//! poses, the unified task list in priority order, and the actions (ordered subsets of the
//! list) with the condition that ends each. [`Mission::load`] checks every key and reports
//! errors with file, line, column and key. Nothing here knows about processes or transport.
#![warn(missing_docs)]

mod config;
pub mod deploy;
mod error;
pub mod lookahead;
mod mission;
mod overrides;
pub mod phase;
pub mod summary;
pub mod tasks;
pub mod view;

pub use deploy::{Deploy, Host};
pub use error::ConfigError;
pub use mission::{
    Action, Condition, Control, ControllerSpec, Coordination, FaultLimits, Mission, ModelName,
    ObjectSpec, Robot, RobotModel, SaturationNorm, Scheme, TaskKind, World,
};
pub use overrides::apply_overrides;
pub use summary::Summary;
pub use tasks::{Kind, Outcome, Task, Twist};
pub use view::View;
