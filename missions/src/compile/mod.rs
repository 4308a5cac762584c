//! The compiler: a mission config (TOML, with `--set` overrides) to a [`Mission`], section
//! by section, every error pointing at its file, line, column and key.
//!
//! Files in dependency order: `raw` (the file as written), `limits` (the bounds of times,
//! rates and counts), `numbers`, `world`, `task`, `actions`, `settings`, `plant`, then this one,
//! which runs them.

mod actions;
mod limits;
mod numbers;
mod plant;
mod raw;
mod settings;
mod task;
mod world;

use std::path::Path;

use crate::compile::actions::compile_actions;
use crate::compile::plant::compile_plant;
pub use crate::compile::plant::MUJOCO_BUILT;
use crate::compile::raw::RawConfig;
use crate::compile::settings::{
    check_controllers, check_course_robots, check_realtime_of, compile_coordination,
    compile_faults, compile_solver, compile_timing,
};
use crate::compile::task::compile_tasks;
use crate::compile::world::{compile_goals, compile_robots, compile_world};
use crate::error::{read_config, ConfigError, Source};
use crate::model::Mission;
use crate::overrides::apply_overrides;

impl Mission {
    /// Reads and compiles a mission file, with `key=value` overrides (`--set`).
    pub fn load(path: impl AsRef<Path>, overrides: &[String]) -> Result<Mission, ConfigError> {
        let (name, text) = read_config(path.as_ref())?;
        Self::parse(&text, &name, overrides)
    }

    /// [`Mission::load`] for a real-time run, with what real time adds: a rate the stack
    /// can honour, a length whose timing samples fit in memory, a hang timeout longer
    /// than a heartbeat and two periods.
    pub fn load_realtime(
        path: impl AsRef<Path>,
        overrides: &[String],
    ) -> Result<Mission, ConfigError> {
        let (name, text) = read_config(path.as_ref())?;
        Self::parse_as(&text, &name, overrides, Clock::Realtime)
    }

    /// Compiles mission `text` (named `file` in errors), with `key=value` overrides.
    pub fn parse(text: &str, file: &str, overrides: &[String]) -> Result<Mission, ConfigError> {
        Self::parse_as(text, file, overrides, Clock::Any)
    }

    /// [`Mission::parse`], for a run on `clock`.
    pub fn parse_as(
        text: &str,
        file: &str,
        overrides: &[String],
        clock: Clock,
    ) -> Result<Mission, ConfigError> {
        let text = apply_overrides(text, file, overrides)?;
        let src = Source {
            name: file,
            text: &text,
        };
        let raw: RawConfig = toml::from_str(&text).map_err(|e| src.toml_error(&e))?;
        let mission = compile(&raw, src)?;
        if clock == Clock::Realtime {
            check_realtime_of(&raw, &mission, src)?;
        }
        Ok(mission)
    }
}

/// The clock a mission is checked for: real time adds bounds ([`Mission::load_realtime`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Clock {
    /// Lockstep or `tandem sim`: the simulated time alone.
    Any,
    /// Real time at `mission.rate_hz`.
    Realtime,
}

/// The mission from its checked config, section by section in file order (so the first
/// error reported is the first one met).
fn compile(raw: &RawConfig, src: Source) -> Result<Mission, ConfigError> {
    let m = &raw.mission;
    let (dt, max_time_s, transition_s, rate_hz) = compile_timing(m, src)?;
    let solver = compile_solver(&m.solver, src)?;
    let world = compile_world(&raw.world, src)?;
    let robots = compile_robots(&raw.robots, src)?;
    let goals = compile_goals(&raw.goals, src)?;
    let tasks = compile_tasks(raw, src, &robots, &goals, &world)?;
    let actions = compile_actions(raw, src, &tasks, &world)?;
    let coordination = compile_coordination(&raw.coordination, src)?;
    check_course_robots(&raw.coordination, &robots, src)?;
    let faults = compile_faults(&raw.faults, src)?;
    let plant = compile_plant(&raw.plant, &robots, &world, src)?;
    let mission = Mission {
        name: m.name.clone(),
        file: src.name.to_string(),
        control: m.control,
        dt,
        max_time_s,
        transition_s,
        rate_hz,
        solver,
        world,
        robots,
        tasks,
        actions,
        coordination,
        faults,
        plant,
    };
    check_controllers(&mission, src)?;
    Ok(mission)
}
