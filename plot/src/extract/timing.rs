//! A real-time run's timing figure: per-tick lateness and latency histograms (or the
//! summary's statistics), and each robot's period stage by stage.

use tandem_messages::protocol::{Stage, STAGES};
use tandem_missions::Mission;
use tandem_recording::Recording;

use super::figure;
use crate::figure::{Content, Figure, Panel, StageSpan};

/// Histogram buckets of the timing figure (us), finer where a 1 ms tick spends its time;
/// the last bucket is open.
pub const TIMING_BUCKETS_US: [f64; 12] = [
    0.0, 25.0, 50.0, 100.0, 150.0, 200.0, 300.0, 400.0, 600.0, 800.0, 1000.0, 2000.0,
];

/// Ticks per bucket of [`TIMING_BUCKETS_US`], labelled by the bucket's lower edge.
pub fn histogram(values: impl Iterator<Item = f64>) -> Vec<(String, f64)> {
    let b = &TIMING_BUCKETS_US;
    let mut counts = vec![0.0; b.len()];
    for v in values {
        let i = b.iter().rposition(|edge| v >= *edge).unwrap_or(0);
        counts[i] += 1.0;
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(i, n)| {
            // The lower edge: short enough for a dozen bars side by side.
            let label = match b.get(i + 1) {
                Some(_) => format!("{}", b[i]),
                None => format!("{}+", b[i]),
            };
            (label, n)
        })
        .collect()
}

/// Per robot: its commands' period as a timeline of its stages (docs/PROTOCOL.md, "One
/// period"), each starting where the medians of the ones before end, from the plant's
/// timing summary. The last stage, the command waiting for the plant's next step, is the
/// period's slack: it is said in the title and not drawn, or it would dwarf the others.
fn stage_panels(mission: &Mission, rec: &Recording) -> Vec<Panel> {
    let Some(t) = &rec.timing else {
        return Vec::new();
    };
    let mut panels = Vec::new();
    for (r, robot) in mission.robots.iter().enumerate() {
        let stages = t.stages_us[r];
        if stages.iter().all(|s| s[2] == 0.0) {
            continue;
        }
        let mut start = 0.0;
        let spans = Stage::ALL[..STAGES - 1]
            .iter()
            .map(|st| {
                let [p50, p99, _] = stages[*st as usize];
                let span = StageSpan {
                    label: st.name().replace('_', " "),
                    start,
                    p50,
                    p99,
                };
                start += p50;
                span
            })
            .collect();
        let [slack50, slack99, _] = stages[Stage::Command as usize];
        panels.push(Panel {
            title: format!(
                "{}: period stages (bar p50, whisker p99); command waits {slack50:.0} us (p99 {slack99:.0})",
                robot.name
            ),
            x_label: "us after the plant's deadline".into(),
            y_label: "stage".into(),
            content: Content::Timeline(spans),
            levels: Vec::new(),
        });
    }
    panels
}

/// Real-time runs: histograms of the per-tick lateness and state-to-command latency the
/// plant stamps into every state; for older recordings, bars of the summary statistics.
pub(super) fn timing_figure(mission: &Mission, rec: &Recording) -> Option<Figure> {
    let per_tick = rec.states.iter().any(|s| s.msg.lateness_us > 0.0);
    let t = rec.timing.as_ref();
    if !per_tick && t.is_none() {
        return None;
    }
    let stats = |v: &[f64; 3]| {
        vec![
            ("p50".to_string(), v[0]),
            ("p99".to_string(), v[1]),
            ("max".to_string(), v[2]),
        ]
    };
    let summary = |v: &[f64; 3]| format!("p50 {:.0}, p99 {:.0}, max {:.0} us", v[0], v[1], v[2]);
    let (x_label, y_label) = if per_tick {
        ("from (us)", "ticks")
    } else {
        ("statistic", "us")
    };
    let panel = |title: String, content: Content| Panel {
        title,
        x_label: x_label.into(),
        y_label: y_label.into(),
        content,
        levels: Vec::new(),
    };
    let lateness_title = match t {
        Some(t) => format!(
            "tick lateness ({}; {} misses, longest run {})",
            summary(&t.lateness_us),
            t.deadline_misses,
            t.longest_miss_run
        ),
        None => "tick lateness behind the deadline".to_string(),
    };
    let lateness = if per_tick {
        histogram(
            rec.states
                .iter()
                .map(|s| s.msg.lateness_us)
                .filter(|v| *v > 0.0),
        )
    } else {
        stats(&t.expect("a summary without per-tick data").lateness_us)
    };
    let mut panels = vec![panel(lateness_title, Content::Bars(lateness))];
    for (r, robot) in mission.robots.iter().enumerate() {
        let title = match t {
            Some(t) => format!(
                "{}: state-to-command latency ({}; {} late)",
                robot.name,
                summary(&t.latency_us[r]),
                t.late_commands[r]
            ),
            None => format!("{}: state-to-command latency", robot.name),
        };
        let content = if per_tick {
            histogram(
                rec.states
                    .iter()
                    .map(|s| s.msg.command_latency_us[r])
                    .filter(|v| *v > 0.0),
            )
        } else {
            stats(&t.expect("a summary without per-tick data").latency_us[r])
        };
        panels.push(panel(title, Content::Bars(content)));
    }
    panels.extend(stage_panels(mission, rec));
    let ticks = t.map_or(rec.states.len() as u64, |t| t.ticks);
    Some(figure(
        "timing",
        &format!(
            "{}: real-time timing over {} ticks ({})",
            mission.name,
            ticks,
            if per_tick {
                "per tick, as the plant stamped each state"
            } else {
                "summary statistics recorded by the plant"
            }
        ),
        // Two per row: the titles carry the statistics.
        panels.len().min(2),
        panels,
    ))
}
