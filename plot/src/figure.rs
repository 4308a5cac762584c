//! Figures as data (panels of named series over time, action spans) and their drawing to
//! PNG and SVG with plotters. Text in the PNG is rendered by ab_glyph with the DejaVu Sans
//! font embedded in the binary: no system font library is involved.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::error::BackendError;
pub use crate::timeline::StageSpan;
use crate::PlotError;

/// A drawing step's result: the backend's error, boxed (its type is the backend's).
type Drawn = Result<(), BackendError>;

/// Width of every figure (px).
pub const WIDTH: u32 = 1400;
/// Height of one row of panels (px).
pub const ROW_HEIGHT: u32 = 320;
/// Height of the figure title (px).
pub const TITLE_HEIGHT: u32 = 50;

/// An action of the mission over `[start, end)` (s).
#[derive(Clone, Debug, PartialEq)]
pub struct Span {
    /// The action's name (its legend).
    pub name: String,
    /// Index of the action (its shade).
    pub action: usize,
    /// When the action started (s).
    pub start: f64,
    /// When the next action started, or the run ended (s).
    pub end: f64,
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stroke {
    /// A continuous line.
    Solid,
    /// A dashed line: a reference, a norm or a second source beside the solid ones.
    Dashed,
}

/// One line: `(x, y)` points; a non-finite `y` breaks the line (a gap).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The legend entry.
    pub label: String,
    /// Index into the palette.
    pub color: usize,
    /// Solid or dashed.
    pub stroke: Stroke,
    /// `(x, y)` in the panel's units, x increasing.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A solid line of `points` labelled `label` in palette colour `color`.
    pub fn new(label: impl Into<String>, color: usize, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            color,
            stroke: Stroke::Solid,
            points,
        }
    }

    /// The same line, dashed.
    pub fn dashed(mut self) -> Self {
        self.stroke = Stroke::Dashed;
        self
    }
}

/// What a panel shows.
#[derive(Clone, Debug, PartialEq)]
pub enum Content {
    /// Lines over time, with the mission's actions shaded.
    Lines(Vec<Series>),
    /// One bar per `(label, value)` (summary statistics).
    Bars(Vec<(String, f64)>),
    /// Stages one after the other on one time axis (a period's), one row each.
    Timeline(Vec<StageSpan>),
}

/// One chart.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Title above the chart (also how tests find it).
    pub title: String,
    /// The x axis, with its unit.
    pub x_label: String,
    /// The y axis, with its unit.
    pub y_label: String,
    /// Lines or bars.
    pub content: Content,
    /// Horizontal reference lines `(label, y)` (limits, thresholds).
    pub levels: Vec<(String, f64)>,
}

impl Panel {
    /// Lines over time (s).
    pub fn lines(
        title: impl Into<String>,
        y_label: impl Into<String>,
        series: Vec<Series>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: "time (s)".into(),
            y_label: y_label.into(),
            content: Content::Lines(series),
            levels: Vec::new(),
        }
    }

    /// The series labelled `label`.
    pub fn series(&self, label: &str) -> Option<&Series> {
        match &self.content {
            Content::Lines(s) => s.iter().find(|s| s.label == label),
            Content::Bars(_) | Content::Timeline(_) => None,
        }
    }
}

/// A figure: a title, panels in a grid, the actions shaded on every time axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// File stem (`altitude_attitude` -> `altitude_attitude.png`, `.svg`).
    pub name: String,
    /// Title above the panels.
    pub title: String,
    /// Panels per row.
    pub columns: usize,
    /// The charts, row by row.
    pub panels: Vec<Panel>,
    /// The mission's actions, shaded on every time axis.
    pub spans: Vec<Span>,
}

impl Figure {
    /// Pixel size `(width, height)` of the drawn figure.
    pub fn size(&self) -> (u32, u32) {
        let rows = self.panels.len().div_ceil(self.columns.max(1)) as u32;
        (WIDTH, TITLE_HEIGHT + rows.max(1) * ROW_HEIGHT)
    }

    /// The panel titled `title`.
    pub fn panel(&self, title: &str) -> Option<&Panel> {
        self.panels.iter().find(|p| p.title == title)
    }

    /// Writes `<dir>/<name>.png` and `<dir>/<name>.svg`; returns both paths.
    pub fn write(&self, dir: &Path) -> Result<[PathBuf; 2], PlotError> {
        register_font();
        let png = dir.join(format!("{}.png", self.name));
        let svg = dir.join(format!("{}.svg", self.name));
        let size = self.size();
        {
            let root = BitMapBackend::new(&png, size).into_drawing_area();
            self.draw(&root)
                .map_err(|e| draw_error("drawing", &png, e))?;
            root.present()
                .map_err(|e| draw_error("writing", &png, e.into()))?;
        }
        {
            let root = SVGBackend::new(&svg, size).into_drawing_area();
            self.draw(&root)
                .map_err(|e| draw_error("drawing", &svg, e))?;
            root.present()
                .map_err(|e| draw_error("writing", &svg, e.into()))?;
        }
        Ok([png, svg])
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| BackendError::from(e);
        root.fill(&WHITE).map_err(err)?;
        let (title, body) = root.split_vertically(TITLE_HEIGHT);
        title
            .draw(&Text::new(
                self.title.clone(),
                (20, 12),
                ("sans-serif", 26).into_font().color(&BLACK),
            ))
            .map_err(err)?;
        let rows = self.panels.len().div_ceil(self.columns.max(1));
        let areas = body.split_evenly((rows.max(1), self.columns.max(1)));
        for (area, panel) in areas.iter().zip(&self.panels) {
            match &panel.content {
                Content::Lines(series) => self.draw_lines(area, panel, series)?,
                Content::Bars(bars) => draw_bars(area, panel, bars)?,
                Content::Timeline(spans) => {
                    let labels = [&panel.title, &panel.x_label, &panel.y_label];
                    crate::timeline::draw_timeline(area, labels, spans)?;
                }
            }
        }
        Ok(())
    }

    fn draw_lines<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        panel: &Panel,
        series: &[Series],
    ) -> Drawn
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| BackendError::from(e);
        let (x0, x1) = self.time_range(series);
        let (y0, y1) = value_range(
            series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .chain(panel.levels.iter().map(|l| l.1)),
        );
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE.mix(0.0))
            .x_desc(&panel.x_label)
            .y_desc(&panel.y_label)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(err)?;
        // The actions: alternating shades, each named at the top of its span.
        for span in &self.spans {
            let shade = SHADES[span.action % SHADES.len()];
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(span.start.max(x0), y0), (span.end.min(x1), y1)],
                    shade.filled(),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    span.name.clone(),
                    (span.start.max(x0), y1),
                    ("sans-serif", 12).into_font().color(&RGBColor(90, 90, 90)),
                )))
                .map_err(err)?;
        }
        for (label, y) in &panel.levels {
            chart
                .draw_series(DashedLineSeries::new(
                    [(x0, *y), (x1, *y)],
                    6,
                    4,
                    BLACK.mix(0.6).stroke_width(1),
                ))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (x1, *y),
                    ("sans-serif", 11)
                        .into_font()
                        .color(&BLACK)
                        .pos(text_anchor_right()),
                )))
                .map_err(err)?;
        }
        for s in series {
            let color = PALETTE[s.color % PALETTE.len()];
            let style = color.stroke_width(2);
            let paths = segments(&s.points)
                .into_iter()
                .flat_map(|seg| strokes(seg, |p| chart.backend_coord(p)))
                .collect::<Vec<_>>();
            for segment in paths {
                match s.stroke {
                    Stroke::Solid => chart.draw_series(LineSeries::new(segment, style)),
                    Stroke::Dashed => {
                        chart.draw_series(DashedLineSeries::new(segment, 8, 5, style))
                    }
                }
                .map_err(err)?;
            }
            // The legend entry, once per series.
            chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                .map_err(err)?
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        if !series.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font(("sans-serif", 12))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.4))
                .draw()
                .map_err(err)?;
        }
        Ok(())
    }

    /// The time axis: the actions' extent, or the data's.
    fn time_range(&self, series: &[Series]) -> (f64, f64) {
        let spans = self.spans.iter().flat_map(|s| [s.start, s.end]);
        let data = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
        value_range_tight(spans.chain(data))
    }
}

fn draw_bars<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    bars: &[(String, f64)],
) -> Drawn
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| BackendError::from(e);
    let top = bars.iter().map(|b| b.1).fold(0.0_f64, f64::max);
    let top = if top > 0.0 { top * 1.15 } else { 1.0 };
    let n = bars.len().max(1) as f64;
    let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5..n - 0.5, 0.0..top)
        .map_err(err)?;
    let counts = bars.iter().all(|b| b.1.fract() == 0.0);
    chart
        .configure_mesh()
        .disable_x_mesh()
        .y_label_formatter(&|y| axis_text(*y, counts))
        .x_labels(bars.len().max(1))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                labels.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(bars.iter().enumerate().map(|(i, (_, v))| {
            let x = i as f64;
            Rectangle::new([(x - 0.35, 0.0), (x + 0.35, *v)], PALETTE[0].filled())
        }))
        .map_err(err)?;
    chart
        .draw_series(bars.iter().enumerate().map(|(i, (_, v))| {
            Text::new(
                bar_text(*v),
                (i as f64 - 0.2, *v + top * 0.02),
                ("sans-serif", 12).into_font().color(&BLACK),
            )
        }))
        .map_err(err)?;
    Ok(())
}

/// A bar's value: a count as an integer, a duration to 0.1.
fn bar_text(v: f64) -> String {
    if v.fract() == 0.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}

/// A value axis label: for counts only whole numbers are labelled.
fn axis_text(y: f64, counts: bool) -> String {
    match (counts, y.fract() == 0.0) {
        (true, true) => format!("{y:.0}"),
        (true, false) => String::new(),
        (false, _) => format!("{y}"),
    }
}

fn text_anchor_right() -> plotters::style::text_anchor::Pos {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    Pos::new(HPos::Right, VPos::Bottom)
}

/// `points` as paths a wide stroke draws whole: one point per pixel, and a new path
/// where the line turns back (the bitmap backend's wide strokes lose the part of a path
/// after a turn sharper than a right angle: a steep drop of the mu curves vanished).
fn strokes(
    points: Vec<(f64, f64)>,
    pixel: impl Fn(&(f64, f64)) -> (i32, i32),
) -> Vec<Vec<(f64, f64)>> {
    let mut paths = vec![Vec::with_capacity(points.len())];
    let mut kept: Vec<(i32, i32)> = Vec::new();
    for p in points {
        let px = pixel(&p);
        if kept.last() == Some(&px) {
            continue;
        }
        if let [.., a, b] = kept[..] {
            let turn = (b.0 - a.0) * (px.0 - b.0) + (b.1 - a.1) * (px.1 - b.1);
            if turn < 0 {
                let from = *paths.last().and_then(|p: &Vec<_>| p.last()).expect("b");
                paths.push(vec![from]);
                kept.clear();
                kept.push(b);
            }
        }
        paths.last_mut().expect("one path").push(p);
        kept.push(px);
    }
    paths
}

/// Runs of finite points.
fn segments(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    points
        .split(|p| !p.1.is_finite() || !p.0.is_finite())
        .filter(|s| !s.is_empty())
        .map(|s| s.to_vec())
        .collect()
}

/// `[min, max]` of the finite values, widened by 5% (and to a unit range when flat).
fn value_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = value_range_tight(values);
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

fn value_range_tight(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        let d = if lo.abs() > 1e-12 {
            lo.abs() * 0.1
        } else {
            1.0
        };
        return (lo - d, hi + d);
    }
    (lo, hi)
}

/// Line colours (distinguishable, colour-blind friendly first).
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
    RGBColor(0, 0, 0),
    RGBColor(120, 80, 160),
];

/// Action shades.
const SHADES: [RGBColor; 4] = [
    RGBColor(235, 242, 250),
    RGBColor(250, 240, 230),
    RGBColor(236, 247, 238),
    RGBColor(245, 236, 247),
];

fn register_font() {
    static FONT: Once = Once::new();
    FONT.call_once(|| {
        let regular = dejavu::sans::regular();
        // `regular` is a valid TrueType font shipped by the `dejavu` crate.
        if plotters::style::register_font("sans-serif", FontStyle::Normal, regular).is_err() {
            panic!("the embedded DejaVu Sans font does not parse");
        }
    });
}

fn draw_error(what: &'static str, path: &Path, source: BackendError) -> PlotError {
    PlotError::Draw {
        what,
        path: path.to_path_buf(),
        source,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_split_lines() {
        let p = vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 2.0), (3.0, 3.0)];
        assert_eq!(
            segments(&p),
            vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]
        );
    }

    #[test]
    fn a_stroke_keeps_one_point_per_pixel_and_breaks_where_the_line_turns_back() {
        let px = |p: &(f64, f64)| (p.0.floor() as i32, p.1.floor() as i32);
        let pts = vec![
            (0.1, 0.0),
            (0.2, 0.0),
            (1.0, 5.0),
            (2.0, 9.0),
            (2.0, 0.5),
            (3.0, 0.2),
        ];
        assert_eq!(
            strokes(pts, px),
            [
                vec![(0.1, 0.0), (1.0, 5.0), (2.0, 9.0)],
                vec![(2.0, 9.0), (2.0, 0.5), (3.0, 0.2)],
            ],
            "the drop from 9 is a path of its own, joined at its top"
        );
    }

    #[test]
    fn counts_are_written_as_integers_and_durations_to_a_tenth() {
        assert_eq!(bar_text(5992.0), "5992");
        assert_eq!(bar_text(12.25), "12.2");
        assert_eq!(axis_text(2000.0, true), "2000");
        assert_eq!(axis_text(0.5, true), "", "no half ticks");
        assert_eq!(axis_text(0.5, false), "0.5");
    }

    #[test]
    fn flat_and_empty_ranges_are_drawable() {
        assert_eq!(value_range_tight(std::iter::empty()), (0.0, 1.0));
        let (lo, hi) = value_range_tight([2.0, 2.0].into_iter());
        assert!(lo < 2.0 && hi > 2.0);
    }
}
