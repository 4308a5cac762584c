//! The mission model: plain data, every name resolved to an index and every number
//! checked. `crate::compile` builds it from a config; nothing here reads a file.
//!
//! Files in dependency order: `kinds`, `plant`, `robot`, `task`, `mission`.

mod kinds;
mod mission;
mod plant;
mod robot;
mod task;

pub use kinds::{Control, Engine, ModelName, SaturationNorm, Scheme, TaskKind};
pub use mission::{Action, Condition, ControllerSpec, Coordination, FaultLimits, Mission};
pub use plant::PlantSettings;
pub use robot::{ObjectSpec, Robot, RobotModel, World};
pub use task::{HeadingTarget, Kind, PosePart, Task, Tolerance};
