//! Action transitions over a unified task list.
//!
//! A mission lists every task once, in priority order (the unified list); an action is the
//! subset of that list it enables. When the mission switches from one action to the next,
//! each task's activation is multiplied by a factor that depends on whether it belongs to
//! the previous action, the current one, both or neither, and on the time since the switch.

use crate::bell::{decreasing, increasing};

/// How a task entering or leaving at an action switch is blended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TransitionShape {
    /// Cosine blend over the transition time.
    #[default]
    Smooth,
    /// Step at the switch (for example into a rigid grasp).
    Binary,
}

/// A set of indices into the unified task list (at most 128 tasks).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct TaskSet(u128);

impl TaskSet {
    /// Largest number of tasks a unified list may hold.
    pub const CAPACITY: usize = 128;

    /// The empty set.
    pub const fn empty() -> Self {
        Self(0)
    }

    /// Adds task `index`. Panics when `index >= CAPACITY`.
    pub fn insert(&mut self, index: usize) {
        assert!(
            index < Self::CAPACITY,
            "task index {index} exceeds TaskSet capacity"
        );
        self.0 |= 1u128 << index;
    }

    /// Whether task `index` is in the set.
    #[inline]
    pub fn contains(&self, index: usize) -> bool {
        index < Self::CAPACITY && (self.0 >> index) & 1 == 1
    }

    /// Number of tasks in the set.
    pub fn len(&self) -> usize {
        self.0.count_ones() as usize
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.0 == 0
    }
}

impl FromIterator<usize> for TaskSet {
    fn from_iter<I: IntoIterator<Item = usize>>(iter: I) -> Self {
        let mut set = Self::empty();
        for i in iter {
            set.insert(i);
        }
        set
    }
}

/// The transition factor of one task, `since_switch` seconds after the switch.
///
/// In both actions: 1. Current only: `Increasing(0, T, 0, 1, t)` (smooth) or 1 (binary).
/// Previous only: `Decreasing(0, T, 0, 1, t)` (smooth) or 0 (binary). Neither: 0.
#[inline]
pub fn transition_factor(
    in_previous: bool,
    in_current: bool,
    since_switch: f64,
    duration: f64,
    shape: TransitionShape,
) -> f64 {
    match (in_previous, in_current, shape) {
        (true, true, _) => 1.0,
        (false, false, _) => 0.0,
        (false, true, TransitionShape::Binary) => 1.0,
        (true, false, TransitionShape::Binary) => 0.0,
        (false, true, TransitionShape::Smooth) => increasing(0.0, duration, 0.0, 1.0, since_switch),
        (true, false, TransitionShape::Smooth) => decreasing(0.0, duration, 0.0, 1.0, since_switch),
    }
}

/// The state of an action switch: which action was active, which is, and since when.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionTransition {
    /// Tasks of the previous action (empty at mission start).
    pub previous: TaskSet,
    /// Tasks of the current action.
    pub current: TaskSet,
    /// Seconds since the switch.
    pub since_switch: f64,
    /// Transition time T.
    pub duration: f64,
    /// Blend shape of this switch.
    pub shape: TransitionShape,
}

impl ActionTransition {
    /// A mission starting in `current`: its tasks fade in from zero like any other switch.
    pub fn start(current: TaskSet, duration: f64, shape: TransitionShape) -> Self {
        Self {
            previous: TaskSet::empty(),
            current,
            since_switch: 0.0,
            duration,
            shape,
        }
    }

    /// Switches to `next`; the current action becomes the previous one.
    pub fn switch_to(&mut self, next: TaskSet, duration: f64, shape: TransitionShape) {
        self.previous = self.current;
        self.current = next;
        self.since_switch = 0.0;
        self.duration = duration;
        self.shape = shape;
    }

    /// Transition factor of task `index` of the unified list.
    #[inline]
    pub fn factor(&self, index: usize) -> f64 {
        transition_factor(
            self.previous.contains(index),
            self.current.contains(index),
            self.since_switch,
            self.duration,
            self.shape,
        )
    }

    /// Whether the blend is over (every factor is 0 or 1).
    pub fn settled(&self) -> bool {
        self.shape == TransitionShape::Binary || self.since_switch >= self.duration
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_cases_smooth() {
        let t = 0.5;
        let d = 2.0;
        let s = TransitionShape::Smooth;
        assert_eq!(transition_factor(true, true, t, d, s), 1.0);
        assert_eq!(transition_factor(false, false, t, d, s), 0.0);
        assert_eq!(
            transition_factor(false, true, t, d, s),
            increasing(0.0, d, 0.0, 1.0, t)
        );
        assert_eq!(
            transition_factor(true, false, t, d, s),
            decreasing(0.0, d, 0.0, 1.0, t)
        );
        assert!(
            transition_factor(false, true, t, d, s) > 0.0
                && transition_factor(false, true, t, d, s) < 0.5
        );
        assert_eq!(transition_factor(false, true, 0.0, d, s), 0.0);
        assert_eq!(transition_factor(false, true, d, d, s), 1.0);
        assert_eq!(transition_factor(true, false, 0.0, d, s), 1.0);
        assert_eq!(transition_factor(true, false, d, d, s), 0.0);
    }

    #[test]
    fn four_cases_binary() {
        let b = TransitionShape::Binary;
        assert_eq!(transition_factor(true, true, 0.0, 2.0, b), 1.0);
        assert_eq!(transition_factor(false, false, 0.0, 2.0, b), 0.0);
        assert_eq!(transition_factor(false, true, 0.0, 2.0, b), 1.0);
        assert_eq!(transition_factor(true, false, 0.0, 2.0, b), 0.0);
    }

    #[test]
    fn switch_fades_previous_tasks_out() {
        let a: TaskSet = [0, 1].into_iter().collect();
        let b: TaskSet = [1, 2].into_iter().collect();
        let mut tr = ActionTransition::start(a, 2.0, TransitionShape::Smooth);
        tr.since_switch = 5.0;
        tr.switch_to(b, 2.0, TransitionShape::Smooth);
        tr.since_switch = 1.0;
        assert!((tr.factor(0) - 0.5).abs() < 1e-15);
        assert_eq!(tr.factor(1), 1.0);
        assert!((tr.factor(2) - 0.5).abs() < 1e-15);
        assert_eq!(tr.factor(3), 0.0);
        assert!(!tr.settled());
    }
}
