//! A panel of [`Content::Timeline`]: one row per stage of a period, each a bar from the
//! stage's start to its end on one time axis (the median), with a whisker to its p99.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::BackendError;

/// One stage of a timeline: it starts where the stages before it end (their
/// medians), and lasts its median, with its p99 as a whisker.
#[derive(Clone, Debug, PartialEq)]
pub struct StageSpan {
    /// The stage.
    pub label: String,
    /// Its start on the axis.
    pub start: f64,
    /// Its median duration.
    pub p50: f64,
    /// Its 99th percentile duration.
    pub p99: f64,
}

/// The bar's and the whisker's colours.
const BAR: RGBColor = RGBColor(31, 119, 180);
const WHISKER: RGBColor = RGBColor(214, 39, 40);

/// Draws `spans` in `area`, the first at the top, under `[title, x label, y label]`.
pub(crate) fn draw_timeline<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    [title, x_label, y_label]: [&String; 3],
    spans: &[StageSpan],
) -> Result<(), BackendError>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| BackendError::from(e);
    let right = spans
        .iter()
        .map(|s| s.start + s.p99.max(s.p50))
        .fold(0.0_f64, f64::max);
    let right = if right > 0.0 { right * 1.1 } else { 1.0 };
    let n = spans.len().max(1);
    let labels: Vec<String> = spans.iter().map(|s| s.label.clone()).collect();
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..right, -0.5..n as f64 - 0.5)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(n)
        .y_label_formatter(&|y| {
            let i = y.round();
            if (y - i).abs() < 1e-6 && i >= 0.0 {
                // Row 0 at the top.
                labels.get(n - 1 - i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(err)?;
    let row = |i: usize| (n - 1 - i) as f64;
    chart
        .draw_series(spans.iter().enumerate().map(|(i, s)| {
            let y = row(i);
            Rectangle::new(
                [(s.start, y - 0.3), (s.start + s.p50, y + 0.3)],
                BAR.filled(),
            )
        }))
        .map_err(err)?;
    chart
        .draw_series(spans.iter().enumerate().map(|(i, s)| {
            let y = row(i);
            PathElement::new(
                [(s.start, y), (s.start + s.p99, y)],
                WHISKER.stroke_width(2),
            )
        }))
        .map_err(err)?;
    chart
        .draw_series(spans.iter().enumerate().map(|(i, s)| {
            Text::new(
                format!("{:.0} / {:.0}", s.p50, s.p99),
                (s.start + s.p99.max(s.p50) + right * 0.01, row(i) + 0.15),
                ("sans-serif", 12).into_font().color(&BLACK),
            )
        }))
        .map_err(err)?;
    Ok(())
}
