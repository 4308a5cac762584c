//! The sections around the tasks: the timing and solver of `[mission]`, `[coordination]`,
//! `[faults]`, and the checks that span sections.

use tandem_tpik::SolverParams;
use toml::Spanned;

use crate::compile::limits::{
    check_fault_limits, check_realtime, count, positive_at_most, within, DT_S, MAX_FAULT_S,
    MAX_TIME_S, RATE_HZ,
};
use crate::compile::numbers::{finite_positive, non_negative_or};
use crate::compile::raw::{RawConfig, RawCoordination, RawFaults, RawMission, RawSolver};
use crate::error::{ConfigError, Source};
use crate::model::{Coordination, FaultLimits, Mission, Robot, RobotModel, Scheme};

/// The timing of `[mission]`: `(dt, max_time_s, transition_s, rate_hz)`, all in seconds
/// but the rate (Hz, `1 / dt` unless given; a given rate is a real-time rate, checked
/// against [`RATE_HZ`] in every mode).
pub(super) fn compile_timing(
    m: &RawMission,
    src: Source,
) -> Result<(f64, f64, f64, f64), ConfigError> {
    let dt = within(src, &m.dt, "mission.dt", DT_S, "s")?;
    let max_time_s = positive_at_most(src, &m.max_time_s, "mission.max_time_s", MAX_TIME_S)?;
    let transition_s = match &m.transition_s {
        Some(t) => positive_at_most(src, t, "mission.transition_s", MAX_TIME_S)?,
        None => 2.0,
    };
    let rate_hz = match &m.rate_hz {
        Some(r) => within(src, r, "mission.rate_hz", RATE_HZ, "Hz")?,
        None => 1.0 / dt,
    };
    Ok((dt, max_time_s, transition_s, rate_hz))
}

/// Real time's own checks ([`check_realtime`]) on the compiled `mission`.
pub(super) fn check_realtime_of(
    raw: &RawConfig,
    mission: &Mission,
    src: Source,
) -> Result<(), ConfigError> {
    let m = &raw.mission;
    let rate = match &m.rate_hz {
        Some(r) => ("mission.rate_hz", r.span(), mission.rate_hz),
        None => ("mission.dt", m.dt.span(), mission.rate_hz),
    };
    let hang = raw
        .faults
        .hang_timeout_s
        .as_ref()
        .map_or(0..0, |s| s.span());
    check_realtime(
        rate,
        (m.max_time_s.span(), mission.max_time_s),
        (hang, mission.faults.hang_timeout_s),
        src,
    )
}

/// `[mission.solver]`: every parameter `>= 0`, the solver's defaults where unset.
pub(super) fn compile_solver(s: &RawSolver, src: Source) -> Result<SolverParams, ConfigError> {
    let defaults = SolverParams::default();
    Ok(SolverParams {
        lambda: non_negative_or(src, &s.lambda, "mission.solver.lambda", defaults.lambda)?,
        threshold: non_negative_or(
            src,
            &s.threshold,
            "mission.solver.threshold",
            defaults.threshold,
        )?,
        eta: non_negative_or(src, &s.eta, "mission.solver.eta", defaults.eta)?,
    })
}

pub(super) fn compile_faults(f: &RawFaults, src: Source) -> Result<FaultLimits, ConfigError> {
    let d = FaultLimits::default();
    let seconds = |v: &Option<Spanned<f64>>, key: &str, default: f64| match v {
        None => Ok(default),
        Some(s) => positive_at_most(src, s, key, MAX_FAULT_S),
    };
    let limits = FaultLimits {
        stale_ticks: count(src, &f.stale_ticks, "faults.stale_ticks", d.stale_ticks)?,
        coop_wait_ticks: count(
            src,
            &f.coop_wait_ticks,
            "faults.coop_wait_ticks",
            d.coop_wait_ticks,
        )?,
        lockstep_watchdog_s: seconds(
            &f.lockstep_watchdog_s,
            "faults.lockstep_watchdog_s",
            d.lockstep_watchdog_s,
        )?,
        max_restarts: count(src, &f.max_restarts, "faults.max_restarts", d.max_restarts)?,
        restart_window_s: seconds(
            &f.restart_window_s,
            "faults.restart_window_s",
            d.restart_window_s,
        )?,
        backoff_initial_s: seconds(
            &f.backoff_initial_s,
            "faults.backoff_initial_s",
            d.backoff_initial_s,
        )?,
        backoff_max_s: seconds(&f.backoff_max_s, "faults.backoff_max_s", d.backoff_max_s)?,
        hang_timeout_s: seconds(&f.hang_timeout_s, "faults.hang_timeout_s", d.hang_timeout_s)?,
        plant_host_timeout_s: seconds(
            &f.plant_host_timeout_s,
            "faults.plant_host_timeout_s",
            d.plant_host_timeout_s,
        )?,
    };
    if limits.backoff_max_s < limits.backoff_initial_s {
        let span = f.backoff_max_s.as_ref().map_or(0..0, |s| s.span());
        return Err(src.error(
            span,
            "faults.backoff_max_s",
            format!(
                "expected at least faults.backoff_initial_s ({} s), found {} s",
                limits.backoff_initial_s, limits.backoff_max_s
            ),
        ));
    }
    let span = |v: &Option<Spanned<f64>>| v.as_ref().map_or(0..0, |s| s.span());
    let spans = (span(&f.hang_timeout_s), span(&f.restart_window_s));
    check_fault_limits(&limits, spans, src)?;
    Ok(limits)
}

/// `[coordination]`: the scheme, the coordinator's weights and scales, the defaults of
/// [`Coordination::default`] where unset.
///
/// The course scheme has neither a constraint scale nor a stress feedback: setting one to
/// anything but its neutral default (what the course runs with) is an error rather than
/// silently ignored.
pub(super) fn compile_coordination(
    c: &RawCoordination,
    src: Source,
) -> Result<Coordination, ConfigError> {
    let d = Coordination::default();
    let scheme = c.scheme.as_ref().map_or(d.scheme, |s| *s.get_ref());
    if scheme == Scheme::Course {
        let extra = [
            (
                "stress_gain",
                &c.stress_gain,
                d.stress_gain,
                "no grasp-stress feedback",
            ),
            (
                "constraint_scale",
                &c.constraint_scale,
                d.constraint_scale,
                "no constraint scale",
            ),
        ];
        for (key, value, neutral, what) in extra {
            if let Some(v) = value.as_ref().filter(|v| *v.get_ref() != neutral) {
                return Err(src.error(
                    v.span(),
                    format!("coordination.{key}"),
                    format!(
                        "the course scheme has {what}: remove `{key}` or use scheme \"tandem\""
                    ),
                ));
            }
        }
    }
    Ok(Coordination {
        scheme,
        mu0: non_negative_or(src, &c.mu0, "coordination.mu0", d.mu0)?,
        stress_gain: non_negative_or(
            src,
            &c.stress_gain,
            "coordination.stress_gain",
            d.stress_gain,
        )?,
        constraint_scale: match &c.constraint_scale {
            Some(v) => finite_positive(src, v, "coordination.constraint_scale")?,
            None => d.constraint_scale,
        },
    })
}

/// The course scheme steps the arms' joints to look ahead (`crate::lookahead`): Pandas only.
pub(super) fn check_course_robots(
    c: &RawCoordination,
    robots: &[Robot],
    src: Source,
) -> Result<(), ConfigError> {
    let Some(scheme) = c.scheme.as_ref().filter(|s| *s.get_ref() == Scheme::Course) else {
        return Ok(());
    };
    match robots.iter().find(|r| !matches!(r.model, RobotModel::Panda(_))) {
        Some(r) => Err(src.error(
            scheme.span(),
            "coordination.scheme",
            format!(
                "the course scheme is the course code's two-Panda mission; robot `{}` is not a panda",
                r.name
            ),
        )),
        None => Ok(()),
    }
}

/// Every controller's task list fits a status message (`MAX_TASKS`).
pub(super) fn check_controllers(mission: &Mission, src: Source) -> Result<(), ConfigError> {
    for c in mission.controllers() {
        if c.tasks.len() > tandem_messages::MAX_TASKS {
            return Err(src.error(
                0..0,
                "tasks",
                format!(
                    "controller `{}` has {} tasks; at most {}",
                    c.name,
                    c.tasks.len(),
                    tandem_messages::MAX_TASKS
                ),
            ));
        }
    }
    Ok(())
}
