//! The logger process: records every topic of a run into MCAP through
//! [`tandem_recording::Recorder`], reports its progress (the lockstep plant paces itself on
//! it), and, restarted, writes a new segment that leaves out what the earlier ones hold.
//!
//! The run's logger (`tandem logger`, [`process`]) and an observer of a running stack
//! (`tandem record`: [`Logger::observer`], which may keep only some topics:
//! [`tandem_recording::TopicFilter`]) are the same [`Logger`] node.

mod node;
pub mod observe;
pub mod process;

pub use node::{Logger, LoggerError};
pub use observe::{Observe, RecordStatus};
