//! Why a recording could not be read or a figure not drawn.

use std::path::PathBuf;

/// A failure of `tandem plot`'s library, naming the file and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// A file or directory could not be read, listed or created.
    #[error("{what} {}", .path.display())]
    File {
        /// `reading`, `listing`, `creating`.
        what: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The input is not what `tandem plot` reads.
    #[error("{}: {expected}", .path.display())]
    NotARecording {
        /// The file or directory given.
        path: PathBuf,
        /// What it is not, and what was expected.
        expected: String,
    },
    /// The MCAP reader refused the file.
    #[error("reading {}", .path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        #[source]
        source: mcap::McapError,
    },
    /// A recorded message is not the payload its topic carries.
    #[error("{}: a {topic} message at t = {t} s", .path.display())]
    Message {
        /// The file.
        path: PathBuf,
        /// Its topic.
        topic: String,
        /// Its log time (s).
        t: f64,
        /// The decoding error.
        #[source]
        source: serde_json::Error,
    },
    /// A run directory's `run.json` is not JSON of a run.
    #[error("{}: not JSON", .path.display())]
    RunJson {
        /// The run.json file.
        path: PathBuf,
        /// The decoding error.
        #[source]
        source: serde_json::Error,
    },
    /// The mission config (given, stored in the recording, or named by run.json).
    #[error("{context}")]
    Mission {
        /// Where the config came from.
        context: &'static str,
        /// The config error (file, line, column, key).
        #[source]
        source: tandem_missions::ConfigError,
    },
    /// Drawing or writing a figure failed (the plotting backend's message).
    #[error("{what} {}: {message}", .path.display())]
    Draw {
        /// `drawing` or `writing`.
        what: &'static str,
        /// The figure's file.
        path: PathBuf,
        /// The backend's error, as text (its type depends on the backend).
        message: String,
    },
}
