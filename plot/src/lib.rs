//! Figures of a tandem run: [`extract`] turns a recording (read back by
//! [`tandem_recording::Recording`]) into figures (data: panels of series, the actions as
//! spans) with the project's own kinematics and tasks, [`figure`] draws them to PNG and SVG.
//! No process wiring: the `tandem plot` command and the gain study call this.
#![warn(missing_docs)]

mod error;
pub mod extract;
pub mod figure;
mod timeline;

use std::path::{Path, PathBuf};

pub use error::{BackendError, PlotError};
pub use figure::{Content, Figure, Panel, Series, Span, Stroke};

/// Where the figures of `input` go by default: `<run dir>/plots` for a run directory (or
/// its `run.mcap`), `<dir>/<stem>-plots` next to any other MCAP file.
pub fn default_out_dir(input: &Path) -> PathBuf {
    if input.is_dir() {
        return input.join("plots");
    }
    let dir = input.parent().unwrap_or(Path::new("."));
    let is_run =
        input.file_name().is_some_and(|n| n == "run.mcap") && dir.join("run.json").is_file();
    if is_run {
        dir.join("plots")
    } else {
        let stem = input
            .file_stem()
            .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
        dir.join(format!("{stem}-plots"))
    }
}

/// Writes every figure into `out` (created if needed); returns the files written.
pub fn write_all(figures: &[Figure], out: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(out).map_err(|source| PlotError::File {
        what: "creating",
        path: out.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    for f in figures {
        files.extend(f.write(out)?);
    }
    Ok(files)
}

/// One run of a parameter study: its label (the value) and the series to compare.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyRun {
    /// The parameter's value in this run (the legend).
    pub label: String,
    /// `(time (s), quantity)` over the run.
    pub points: Vec<(f64, f64)>,
    /// When each action started (name, s), for the legend.
    pub actions: Vec<(String, f64)>,
    /// Whether the mission completed in this run.
    pub completed: bool,
}

/// One comparison figure: `quantity` (with its unit) over time, one line per run.
pub fn study_figure(title: &str, quantity: &str, runs: &[StudyRun]) -> Figure {
    let series = runs
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let last = r
                .actions
                .last()
                .map_or(String::new(), |(name, t)| format!(", {name} from {t:.1} s"));
            let end = if r.completed {
                "completed"
            } else {
                "not completed"
            };
            Series::new(format!("{} ({end}{last})", r.label), i, r.points.clone())
        })
        .collect();
    Figure {
        name: "gain_study".into(),
        title: title.into(),
        columns: 1,
        panels: vec![Panel::lines(quantity, quantity, series)],
        spans: Vec::new(),
    }
}
