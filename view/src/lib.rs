//! The live 3D view of a running stack (`tandem view`): its messages on the Foxglove
//! WebSocket protocol, through Foxglove's own SDK, with the recording's channels and field
//! names (the payloads in JSON, where a recording has CDR: one layout serves a live and a
//! recorded run).
//!
//! - [`Rates`]: how often each channel may send (wall time), and what it held back.
//! - [`Assets`]: the robots' models the view serves (fetch-asset), nothing outside them.
//! - [`LiveView`]: the server, its channels, and one message at a time.
//!
//! No process here: `tandem view` (the root crate) joins the run as an observer and feeds
//! the view what it reads.
#![warn(missing_docs)]

mod assets;
mod bind;
mod live;
mod rates;

pub use assets::{AssetError, Assets, PANDA_URDF_DIR};
pub use bind::{bind_arg, parse_bind, BindError, DEFAULT_BIND};
pub use live::{LiveView, ViewError};
pub use rates::{Rate, Rates};
