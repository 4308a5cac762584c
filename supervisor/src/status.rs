//! The status line a launch shows while it runs.

use std::time::Instant;

use tandem_missions::Mission;

use crate::watch::Latest;

/// The spinner of the status line (children's output goes around it, see `child`).
pub fn status_bar() -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg}").expect("valid template"),
    );
    bar
}

/// The status line: the simulated time, the action, the rate, how old the newest state
/// is and the grasp stress.
pub fn status_text(mission: &Mission, latest: &Latest, started: Instant) -> String {
    let Some(s) = latest.state else {
        return "waiting for the plant".into();
    };
    let action = latest
        .phase
        .map_or("-", |p| mission.actions[p.action as usize].name.as_str());
    let rate = s.header.tick as f64 / started.elapsed().as_secs_f64().max(1e-9);
    let lag_us = (tandem_bus::now_ns().saturating_sub(s.header.stamp_ns)) as f64 / 1e3;
    format!(
        "t = {:7.2} s  action {:<14}  {:7.0} ticks/s  state age {:6.0} us  stress {:.3} mm",
        s.time_s,
        action,
        rate,
        lag_us,
        s.object.stress_position_m * 1e3
    )
}
