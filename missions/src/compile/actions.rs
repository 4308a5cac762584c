//! `[[actions]]`: the ordered subsets of the task list and what ends each.

use tandem_tpik::{TaskSet, TransitionShape};
use toml::Spanned;

use crate::compile::numbers::{finite_or, non_negative_or};
use crate::compile::raw::{RawCondition, RawConfig, Shape};
use crate::error::{ConfigError, Source};
use crate::model::{Action, Condition, Control, Task, World};

/// Index of the task `name` in the unified list, or an error at `key` listing the tasks.
fn task_index(
    src: Source,
    tasks: &[Task],
    name: &Spanned<String>,
    key: &str,
) -> Result<usize, ConfigError> {
    tasks
        .iter()
        .position(|t| &t.name == name.get_ref())
        .ok_or_else(|| {
            src.error(
                name.span(),
                key,
                format!(
                    "no task named `{}` in the unified list (tasks are: {})",
                    name.get_ref(),
                    tasks
                        .iter()
                        .map(|t| t.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })
}

/// `[[actions]]`: at least one, at most `MAX_ACTIONS`; while the object is held with
/// per-robot control every action is cooperative.
pub(super) fn compile_actions(
    raw: &RawConfig,
    src: Source,
    tasks: &[Task],
    world: &World,
) -> Result<Vec<Action>, ConfigError> {
    if raw.actions.is_empty() {
        return Err(src.error(0..0, "actions", "a mission needs at least one action"));
    }
    if raw.actions.len() > tandem_messages::MAX_ACTIONS {
        return Err(src.error(
            0..0,
            "actions",
            format!("at most {} actions", tandem_messages::MAX_ACTIONS),
        ));
    }
    let control = raw.mission.control;
    let mut actions: Vec<Action> = Vec::new();
    for a in &raw.actions {
        let a = a.get_ref();
        let key = format!("actions.{}", a.name.get_ref());
        let mut set = TaskSet::empty();
        for t in &a.tasks {
            set.insert(task_index(src, tasks, t, &format!("{key}.tasks"))?);
        }
        if a.cooperative && control != Control::PerRobot {
            return Err(src.error(
                a.name.span(),
                &key,
                "a cooperative action needs `mission.control = \"per_robot\"`",
            ));
        }
        let holding = a.grasp || actions.iter().any(|x| x.grasp);
        let naive = raw.mission.naive_baseline;
        if holding && control == Control::PerRobot && !a.cooperative && !naive {
            return Err(src.error(
                a.name.span(),
                &key,
                "the arms hold the object in this action: with per-robot control it must be `cooperative = true` \
                 (never non-cooperative motion while grasping, unless `mission.naive_baseline = true`)",
            ));
        }
        if (a.cooperative || a.grasp) && world.object.is_none() {
            return Err(src.error(a.name.span(), &key, "grasping needs `[world.object]`"));
        }
        actions.push(Action {
            name: a.name.get_ref().clone(),
            tasks: set,
            cooperative: a.cooperative,
            grasp: a.grasp,
            transition: match a.transition {
                Some(Shape::Binary) => TransitionShape::Binary,
                _ => TransitionShape::Smooth,
            },
            until: compile_condition(src, tasks, a.until.as_ref(), &key)?,
        });
    }
    Ok(actions)
}

/// An action's `until` (of the action at `key`): activation threshold 0.5 unless given.
fn compile_condition(
    src: Source,
    tasks: &[Task],
    until: Option<&Spanned<RawCondition>>,
    key: &str,
) -> Result<Condition, ConfigError> {
    let Some(c) = until else {
        return Ok(Condition {
            engaged_above: 0.5,
            ..Condition::default()
        });
    };
    let c = c.get_ref();
    let mut reached = Vec::new();
    for t in &c.reached {
        reached.push(task_index(src, tasks, t, &format!("{key}.until.reached"))?);
    }
    let mut engaged = Vec::new();
    for t in &c.engaged {
        engaged.push(task_index(src, tasks, t, &format!("{key}.until.engaged"))?);
    }
    Ok(Condition {
        reached,
        engaged,
        engaged_above: finite_or(
            src,
            &c.engaged_above,
            &format!("{key}.until.engaged_above"),
            0.5,
        )?,
        after_s: non_negative_or(src, &c.after_s, &format!("{key}.until.after_s"), 0.0)?,
    })
}
