//! Why a figure could not be drawn or written.

use std::path::PathBuf;

/// A drawing backend's error (its type is the backend's: bitmap or SVG).
pub type BackendError = Box<dyn std::error::Error + Send + Sync>;

/// A failure of `tandem plot`'s drawing, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output directory could not be created.
    #[error("{what} {}", .path.display())]
    File {
        /// `creating`.
        what: &'static str,
        /// The directory.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// Drawing or writing a figure failed.
    #[error("{what} {}", .path.display())]
    Draw {
        /// `drawing` or `writing`.
        what: &'static str,
        /// The figure's file.
        path: PathBuf,
        /// The plotting backend's error.
        #[source]
        source: BackendError,
    },
}
