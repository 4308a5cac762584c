//! Missions of tandem: the TOML config schema, the task library, and the mission phases.
//!
//! A mission file names its robots, its world (table, seabed, nodule, object), named goal
//! poses, the unified task list in priority order, and the actions (ordered subsets of the
//! list) with the condition that ends each. [`Mission::load`] checks every key and reports
//! errors with file, line, column and key. Nothing here knows about processes or transport.
//!
//! The files depend on each other in this order only (each uses those before it, none
//! after it):
//!
//! 1. `error`: config errors that point into the file, shared by every config of tandem
//!    (`tandem-deploy` reads its deployment files with them);
//! 2. `overrides`: `--set key=value` applied to the text;
//! 3. `model/` (`kinds`, `robot`, `task`, `mission`): the compiled mission as data;
//! 4. `compile/` (`raw`, `limits`, `numbers`, `world`, `task`, `actions`, `settings`,
//!    `mod`): the config compiled into the model ([`Mission::load`], [`Mission::parse`]),
//!    every bound checked ([`Mission::load_realtime`] adds real time's);
//! 5. `view`: what a controller knows of its robots at one tick;
//! 6. `tasks/` (`level`, `pose`, `vehicle`, `arm`, `cooperation`, `projector`, `apply`):
//!    the task library, evaluated on a view;
//! 7. `lookahead`, `phase`, `summary`: the course scheme's look-ahead, the mission phases,
//!    the result of a run.
//!
//! A directory's `mod.rs` declares its files and re-exports what the others use; the files
//! inside import each other by their own paths (`crate::tasks::level`), never through it.
#![warn(missing_docs)]

mod compile;
mod error;
pub mod lookahead;
mod model;
mod overrides;
pub mod phase;
pub mod summary;
pub mod tasks;
pub mod view;

pub use compile::{Clock, MUJOCO_BUILT};
pub use error::{read_config, ConfigError, Source};
pub use model::{
    Action, Condition, Control, ControllerSpec, Coordination, Engine, FaultLimits, Mission,
    ModelName, ObjectSpec, PlantSettings, Robot, RobotModel, SaturationNorm, Scheme, TaskKind,
    World,
};
pub use overrides::apply_overrides;
pub use summary::Summary;
pub use tasks::{Kind, Outcome, Task, Twist};
pub use view::View;
