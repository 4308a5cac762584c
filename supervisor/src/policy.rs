//! What the supervisor decides, as a pure state machine: the children's lifecycle (start in
//! order, restart with backoff, give up, kill a hang, stop in order). The wiring reports what
//! it observed with the time, and carries out the actions; time is an input (monotonic ns),
//! so the tests drive it.

use std::time::Duration;

use tandem_messages::Role;
use tandem_missions::FaultLimits;
use tandem_runtime::Topology;

/// How long a child may take to report ready at the start of a run.
pub const READY_TIMEOUT: Duration = Duration::from_secs(20);

/// Where one child is in its life.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ChildState {
    /// Not started yet: an earlier one is still starting.
    Waiting,
    /// Spawned at the start of the run (`since`, ns), not ready yet.
    Starting { since: u64 },
    /// Up; `heard` is when it was last heard from (a message or its heartbeat), once it
    /// has been since its (re)start.
    Running { heard: Option<u64> },
    /// Exited; restarted at `until` (ns).
    BackingOff { until: u64 },
    /// Restarted too often: not restarted again.
    GivenUp,
    /// Stopped at the end of the run.
    Stopped,
}

/// What the wiring observed.
#[derive(Clone, Debug, PartialEq)]
pub enum Observed {
    /// Time passed (deadlines: ready timeout, hang timeout, backoff).
    Time,
    /// A child published its ready event.
    Ready(Role),
    /// A child was heard from (any message, or its heartbeat).
    Heard(Role),
    /// A child exited (it was reaped).
    Exited(Role),
    /// The plant published a state: a restarted plant can resume from it.
    Checkpoint,
    /// SIGINT or SIGTERM.
    StopRequested,
    /// The plant reported the end of the run.
    PlantFinished,
}

/// Why the start of the run failed.
#[derive(Clone, Debug, PartialEq)]
pub enum StartFailure {
    /// The child exited before it was ready.
    Exited(Role),
    /// The child did not report ready within [`READY_TIMEOUT`], or the run was stopped
    /// while it started.
    NotReady(Role),
}

impl StartFailure {
    /// The child that did not start.
    pub fn role(&self) -> &Role {
        match self {
            Self::Exited(r) | Self::NotReady(r) => r,
        }
    }
}

/// What the wiring does, in the order given.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Start the child (the first time).
    Spawn(Role),
    /// SIGKILL a hanging child (its exit is observed later, like any).
    Kill { child: Role, silent: Duration },
    /// Publish the child's exit.
    PublishExited(Role),
    /// Publish that the child is given up on (after `restarts` restarts in the window).
    GiveUp { child: Role, restarts: usize },
    /// The child will be restarted after `delay`.
    BackOff { child: Role, delay: Duration },
    /// Send the dead plant's last state, for its restart to resume from.
    RestoreCheckpoint,
    /// Remove the dead processes' iceoryx2 resources before a new one joins.
    CleanDeadNodes,
    /// Start the child again (`--resume` for a plant with a checkpoint) and publish it.
    Restart { child: Role, resume: bool },
    /// Stop the child (SIGTERM, then SIGKILL), in the stop order.
    Stop(Role),
    /// The start failed: stop what runs and end the run with this error.
    Abort(StartFailure),
}

/// The phase of the whole run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    /// Starting the `next` child of the start order.
    Starting {
        next: usize,
    },
    Running,
    Stopping,
    Aborted,
}

/// One child's lifecycle and restart history.
#[derive(Clone, Debug)]
struct Slot {
    role: Role,
    state: ChildState,
    /// Restart times (ns).
    restarts: Vec<u64>,
}

/// The supervisor's decisions over the children of one run.
#[derive(Clone, Debug)]
pub struct Policy {
    /// In start order.
    slots: Vec<Slot>,
    stop_order: Vec<Role>,
    limits: FaultLimits,
    phase: Phase,
    checkpoint: bool,
}

/// How long `role` may be silent before it is killed as hung (ns): the mission's hang
/// timeout, for the logger at most [`LOGGER_HANG`](tandem_bus::limits::LOGGER_HANG), so
/// that its successor's history still holds everything it did not record.
fn hang_limit(limits: &FaultLimits, role: &Role) -> u64 {
    let hang = Duration::from_secs_f64(limits.hang_timeout_s);
    ns(match role {
        Role::Logger => hang.min(tandem_bus::limits::LOGGER_HANG),
        _ => hang,
    })
}

fn ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

impl Policy {
    /// The policy of the processes of `topology` (with the logger when `record`).
    pub fn new(topology: &Topology, record: bool, limits: FaultLimits) -> Self {
        Self {
            slots: topology
                .start_order(record)
                .into_iter()
                .map(|role| Slot {
                    role,
                    state: ChildState::Waiting,
                    restarts: Vec::new(),
                })
                .collect(),
            stop_order: topology.stop_order(record),
            limits,
            phase: Phase::Starting { next: 0 },
            checkpoint: false,
        }
    }

    /// The children, in start order.
    pub fn roles(&self) -> impl Iterator<Item = &Role> {
        self.slots.iter().map(|s| &s.role)
    }

    /// Where `child` is.
    pub fn state(&self, child: &Role) -> Option<ChildState> {
        self.slots
            .iter()
            .find(|s| s.role == *child)
            .map(|s| s.state)
    }

    /// The children that may exit now (spawned and not known dead): the wiring reaps these.
    pub fn alive(&self) -> Vec<Role> {
        self.slots
            .iter()
            .filter(|s| {
                matches!(
                    s.state,
                    ChildState::Starting { .. } | ChildState::Running { .. }
                )
            })
            .map(|s| s.role.clone())
            .collect()
    }

    /// Whether every child was started and reported ready.
    pub fn started(&self) -> bool {
        !matches!(self.phase, Phase::Starting { .. })
    }

    /// Whether the run is over: every child stopped (or given up), or the start failed.
    pub fn finished(&self) -> bool {
        match self.phase {
            Phase::Aborted => true,
            Phase::Stopping => self.alive().is_empty(),
            _ => false,
        }
    }

    /// The nearest time (ns) at which [`Observed::Time`] may lead to an action: a due
    /// restart, a hang timeout or a ready timeout.
    pub fn next_deadline(&self) -> Option<u64> {
        let judging = self.phase == Phase::Running;
        self.slots
            .iter()
            .filter_map(|s| match s.state {
                ChildState::BackingOff { until } => Some(until),
                ChildState::Starting { since } => Some(since.saturating_add(ns(READY_TIMEOUT))),
                ChildState::Running { heard: Some(at) } if judging => {
                    Some(at.saturating_add(self.hang_of(&s.role)))
                }
                _ => None,
            })
            .min()
    }

    fn hang_of(&self, role: &Role) -> u64 {
        hang_limit(&self.limits, role)
    }

    /// The first action of the run: start the first child.
    pub fn start(&mut self, now: u64) -> Vec<Action> {
        let mut out = Vec::new();
        self.spawn_next(now, &mut out);
        out
    }

    /// What to do about `observed` at `now` (ns).
    pub fn step(&mut self, now: u64, observed: Observed) -> Vec<Action> {
        let mut out = Vec::new();
        match observed {
            Observed::Time => self.deadlines(now, &mut out),
            Observed::Ready(role) => self.ready(now, &role, &mut out),
            Observed::Heard(role) => {
                if let Some(ChildState::Running { heard }) =
                    self.slot_mut(&role).map(|s| &mut s.state)
                {
                    *heard = Some(now);
                }
            }
            Observed::Exited(role) => self.exited(now, &role, &mut out),
            Observed::Checkpoint => self.checkpoint = true,
            Observed::StopRequested | Observed::PlantFinished => self.stop(&mut out),
        }
        out
    }

    fn slot_mut(&mut self, role: &Role) -> Option<&mut Slot> {
        self.slots.iter_mut().find(|s| s.role == *role)
    }

    fn spawn_next(&mut self, now: u64, out: &mut Vec<Action>) {
        let Phase::Starting { next } = self.phase else {
            return;
        };
        match self.slots.get_mut(next) {
            Some(slot) => {
                slot.state = ChildState::Starting { since: now };
                out.push(Action::Spawn(slot.role.clone()));
            }
            None => self.phase = Phase::Running,
        }
    }

    fn ready(&mut self, now: u64, role: &Role, out: &mut Vec<Action>) {
        let Some(slot) = self.slot_mut(role) else {
            return;
        };
        if let ChildState::Starting { .. } = slot.state {
            slot.state = ChildState::Running { heard: None };
            if let Phase::Starting { next } = &mut self.phase {
                *next += 1;
            }
            self.spawn_next(now, out);
        }
    }

    fn abort(&mut self, failure: StartFailure, out: &mut Vec<Action>) {
        self.phase = Phase::Aborted;
        out.push(Action::Abort(failure));
    }

    /// Ready timeout, hang timeout and due restarts.
    fn deadlines(&mut self, now: u64, out: &mut Vec<Action>) {
        let hang_of = |role: &Role| hang_limit(&self.limits, role);
        if matches!(self.phase, Phase::Stopping | Phase::Aborted) {
            return;
        }
        let judging = self.phase == Phase::Running;
        let mut late = None;
        for slot in &mut self.slots {
            match &mut slot.state {
                ChildState::Starting { since }
                    if now.saturating_sub(*since) > ns(READY_TIMEOUT) =>
                {
                    late = Some(slot.role.clone());
                }
                ChildState::Running { heard: Some(at) }
                    if judging && now.saturating_sub(*at) > hang_of(&slot.role) =>
                {
                    out.push(Action::Kill {
                        child: slot.role.clone(),
                        silent: Duration::from_nanos(now - *at),
                    });
                    // Judged again once it is heard from.
                    slot.state = ChildState::Running { heard: None };
                }
                ChildState::BackingOff { until } if now >= *until => {
                    slot.restarts.push(now);
                    slot.state = ChildState::Running { heard: None };
                    let resume = slot.role == Role::Plant && self.checkpoint;
                    out.push(Action::Restart {
                        child: slot.role.clone(),
                        resume,
                    });
                }
                _ => {}
            }
        }
        if let Some(role) = late {
            self.abort(StartFailure::NotReady(role), out);
        }
    }

    fn exited(&mut self, now: u64, role: &Role, out: &mut Vec<Action>) {
        let Some(i) = self.slots.iter().position(|s| s.role == *role) else {
            return;
        };
        match (self.phase, self.slots[i].state) {
            (Phase::Aborted, _) | (Phase::Stopping, ChildState::GivenUp) => {}
            (Phase::Stopping, _) => self.slots[i].state = ChildState::Stopped,
            (_, ChildState::Starting { .. }) => {
                self.abort(StartFailure::Exited(role.clone()), out);
            }
            (_, ChildState::Running { .. }) => self.restart_later(i, now, out),
            _ => {}
        }
    }

    /// A running child exited: publish it, then give up on it (and stop the run) or restart
    /// it after its backoff (the plant from its checkpoint).
    fn restart_later(&mut self, i: usize, now: u64, out: &mut Vec<Action>) {
        let limits = self.limits;
        let slot = &mut self.slots[i];
        let role = slot.role.clone();
        out.push(Action::PublishExited(role.clone()));
        let window = ns(Duration::from_secs_f64(limits.restart_window_s));
        slot.restarts.retain(|t| now.saturating_sub(*t) < window);
        let n = slot.restarts.len();
        if n as u64 >= limits.max_restarts {
            slot.state = ChildState::GivenUp;
            out.push(Action::GiveUp {
                child: role,
                restarts: n,
            });
            self.stop(out);
            return;
        }
        // Exponential backoff, capped.
        let delay = Duration::from_secs_f64(
            (limits.backoff_initial_s * 2f64.powi(n as i32)).min(limits.backoff_max_s),
        );
        slot.state = ChildState::BackingOff {
            until: now.saturating_add(ns(delay)),
        };
        let plant = role == Role::Plant;
        out.push(Action::BackOff { child: role, delay });
        if plant {
            out.push(Action::RestoreCheckpoint);
        }
        out.push(Action::CleanDeadNodes);
    }

    /// The orderly stop: the plant first (robots held, final state and timing published),
    /// the logger last (it records everything up to the end). A stop while the run starts
    /// fails the start.
    fn stop(&mut self, out: &mut Vec<Action>) {
        match self.phase {
            Phase::Starting { next } => {
                let role = self.slots[next.min(self.slots.len() - 1)].role.clone();
                self.abort(StartFailure::NotReady(role), out);
            }
            Phase::Running => {
                self.phase = Phase::Stopping;
                for role in &self.stop_order {
                    out.push(Action::Stop(role.clone()));
                }
            }
            Phase::Stopping | Phase::Aborted => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn cooperative() -> Topology {
        Topology::of(&tandem_testkit::mission("cooperative"))
    }

    fn limits() -> FaultLimits {
        FaultLimits {
            max_restarts: 3,
            restart_window_s: 10.0,
            backoff_initial_s: 0.02,
            backoff_max_s: 0.1,
            hang_timeout_s: 1.0,
            ..FaultLimits::default()
        }
    }

    /// A policy whose every child started and reported ready by `t` = 0.
    fn running() -> Policy {
        let topology = cooperative();
        let mut p = Policy::new(&topology, true, limits());
        p.start(0);
        for role in topology.start_order(true) {
            p.step(0, Observed::Ready(role));
        }
        assert!(p.started());
        p
    }

    fn left() -> Role {
        Role::controller("left")
    }

    #[test]
    fn each_child_starts_after_the_previous_one_is_ready() {
        let topology = cooperative();
        let order = topology.start_order(true);
        let mut p = Policy::new(&topology, true, limits());
        assert_eq!(p.start(0), [Action::Spawn(order[0].clone())]);
        // Nothing else starts while the first one is not ready, nor on others' news.
        assert!(p.step(5 * MS, Observed::Time).is_empty());
        assert!(p.step(5 * MS, Observed::Ready(order[2].clone())).is_empty());
        assert_eq!(p.state(&order[1]), Some(ChildState::Waiting));
        for (i, role) in order.iter().enumerate() {
            let next = p.step(10 * MS, Observed::Ready(role.clone()));
            match order.get(i + 1) {
                Some(n) => assert_eq!(next, [Action::Spawn(n.clone())]),
                None => assert!(next.is_empty()),
            }
        }
        assert!(p.started());
        assert_eq!(order.first(), Some(&Role::Logger));
        assert_eq!(order.last(), Some(&Role::Plant));
    }

    #[test]
    fn the_stop_goes_plant_first_and_logger_last_and_ends_when_all_exited() {
        let mut p = running();
        let actions = p.step(MS, Observed::PlantFinished);
        let stops: Vec<Role> = actions
            .into_iter()
            .map(|a| match a {
                Action::Stop(r) => r,
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(stops.first(), Some(&Role::Plant));
        assert_eq!(stops.last(), Some(&Role::Logger));
        assert_eq!(stops, cooperative().stop_order(true));
        // A second request changes nothing.
        assert!(p.step(MS, Observed::StopRequested).is_empty());
        assert!(!p.finished());
        for r in stops {
            assert!(p.step(2 * MS, Observed::Exited(r)).is_empty());
        }
        assert!(p.finished());
    }

    #[test]
    fn the_backoff_doubles_at_each_restart_up_to_its_cap() {
        let mut p = Policy::new(
            &cooperative(),
            true,
            FaultLimits {
                max_restarts: 100,
                ..limits()
            },
        );
        p.start(0);
        for r in cooperative().start_order(true) {
            p.step(0, Observed::Ready(r));
        }
        let mut now = 0;
        let mut delays = Vec::new();
        for _ in 0..5 {
            let a = p.step(now, Observed::Exited(left()));
            let delay = a
                .iter()
                .find_map(|a| match a {
                    Action::BackOff { child, delay } if *child == left() => Some(*delay),
                    _ => None,
                })
                .unwrap();
            assert_eq!(a.last(), Some(&Action::CleanDeadNodes));
            delays.push(delay.as_millis());
            assert_eq!(p.next_deadline(), Some(now + ns(delay)));
            // Not before the delay, then exactly once.
            assert!(p.step(now + ns(delay) - 1, Observed::Time).is_empty());
            now += ns(delay);
            assert_eq!(
                p.step(now, Observed::Time),
                [Action::Restart {
                    child: left(),
                    resume: false
                }]
            );
            assert!(p.step(now, Observed::Time).is_empty());
        }
        assert_eq!(delays, [20, 40, 80, 100, 100]);
    }

    #[test]
    fn too_many_restarts_within_the_window_are_given_up_and_the_run_stops() {
        let mut p = running();
        let gave_up = |a: &[Action]| a.iter().any(|a| matches!(a, Action::GiveUp { .. }));
        let mut now = 0;
        // Restarts further apart than the window: the old ones are forgotten, never given up.
        for _ in 0..4 {
            assert!(!gave_up(&p.step(now, Observed::Exited(left()))));
            now += 11_000 * MS;
            assert!(matches!(
                p.step(now, Observed::Time)[..],
                [Action::Restart { .. }]
            ));
        }
        // Three restarts within 10 s: the next exit is given up on.
        for _ in 0..2 {
            assert!(!gave_up(&p.step(now, Observed::Exited(left()))));
            now += 200 * MS;
            assert!(matches!(
                p.step(now, Observed::Time)[..],
                [Action::Restart { .. }]
            ));
        }
        let a = p.step(now, Observed::Exited(left()));
        assert_eq!(a[0], Action::PublishExited(left()));
        assert_eq!(
            a[1],
            Action::GiveUp {
                child: left(),
                restarts: 3
            }
        );
        assert_eq!(a[2], Action::Stop(Role::Plant));
        assert_eq!(p.state(&left()), Some(ChildState::GivenUp));
        // Never restarted again.
        assert!(p.step(now + 10_000 * MS, Observed::Time).is_empty());
        for r in cooperative().stop_order(true) {
            p.step(now, Observed::Exited(r));
        }
        assert!(p.finished());
        assert_eq!(p.state(&left()), Some(ChildState::GivenUp));
    }

    #[test]
    fn a_silent_child_is_killed_after_the_hang_timeout_and_judged_again_when_heard() {
        let mut p = running();
        // Not heard from since its start: not judged.
        assert!(p.step(5_000 * MS, Observed::Time).is_empty());
        p.step(5_000 * MS, Observed::Heard(left()));
        assert_eq!(p.next_deadline(), Some(6_000 * MS));
        assert!(p.step(6_000 * MS, Observed::Time).is_empty());
        assert_eq!(
            p.step(6_001 * MS, Observed::Time),
            [Action::Kill {
                child: left(),
                silent: Duration::from_millis(1001)
            }]
        );
        // Killed once, not again while its exit is pending.
        assert!(p.step(8_000 * MS, Observed::Time).is_empty());
        let a = p.step(8_000 * MS, Observed::Exited(left()));
        assert_eq!(a[0], Action::PublishExited(left()));
    }

    #[test]
    fn a_silent_logger_is_killed_sooner_so_that_its_successor_records_what_it_missed() {
        let mut p = running();
        let hang = tandem_bus::limits::LOGGER_HANG.as_nanos() as u64;
        p.step(5_000 * MS, Observed::Heard(Role::Logger));
        p.step(5_000 * MS, Observed::Heard(left()));
        assert_eq!(p.next_deadline(), Some(5_000 * MS + hang));
        assert_eq!(
            p.step(5_000 * MS + hang + MS, Observed::Time),
            [Action::Kill {
                child: Role::Logger,
                silent: Duration::from_nanos(hang + MS)
            }]
        );
        // A mission's shorter hang timeout holds for the logger too.
        let short = FaultLimits {
            hang_timeout_s: 0.1,
            ..limits()
        };
        assert_eq!(hang_limit(&short, &Role::Logger), 100 * MS);
        assert_eq!(hang_limit(&limits(), &left()), 1_000 * MS);
    }

    #[test]
    fn hangs_are_not_judged_while_the_run_starts() {
        let topology = cooperative();
        let order = topology.start_order(true);
        let mut p = Policy::new(&topology, true, limits());
        p.start(0);
        p.step(0, Observed::Ready(order[0].clone()));
        p.step(0, Observed::Heard(order[0].clone()));
        assert!(p.step(5_000 * MS, Observed::Time).is_empty());
    }

    #[test]
    fn a_child_exiting_during_the_stop_is_not_restarted() {
        let mut p = running();
        p.step(MS, Observed::StopRequested);
        assert!(p.step(2 * MS, Observed::Exited(left())).is_empty());
        assert_eq!(p.state(&left()), Some(ChildState::Stopped));
        assert!(p.step(10_000 * MS, Observed::Time).is_empty());
        // A child backing off when the stop came is not restarted either.
        let mut p = running();
        p.step(MS, Observed::Exited(left()));
        p.step(2 * MS, Observed::StopRequested);
        assert!(p.step(10_000 * MS, Observed::Time).is_empty());
        assert!(!p.alive().contains(&left()));
    }

    #[test]
    fn a_restarted_plant_resumes_from_its_checkpoint() {
        let mut p = running();
        // No state yet: a fresh start.
        p.step(MS, Observed::Exited(Role::Plant));
        assert_eq!(
            p.step(100 * MS, Observed::Time),
            [Action::Restart {
                child: Role::Plant,
                resume: false
            }]
        );
        p.step(200 * MS, Observed::Checkpoint);
        let a = p.step(300 * MS, Observed::Exited(Role::Plant));
        // Its checkpoint goes out before its resources are cleaned and it is restarted.
        let restore = a
            .iter()
            .position(|a| *a == Action::RestoreCheckpoint)
            .unwrap();
        let clean = a.iter().position(|a| *a == Action::CleanDeadNodes).unwrap();
        assert!(restore < clean);
        assert_eq!(
            p.step(400 * MS, Observed::Time),
            [Action::Restart {
                child: Role::Plant,
                resume: true
            }]
        );
        // Other children restart without a checkpoint.
        let a = p.step(500 * MS, Observed::Exited(left()));
        assert!(!a.contains(&Action::RestoreCheckpoint));
        assert_eq!(
            p.step(600 * MS, Observed::Time),
            [Action::Restart {
                child: left(),
                resume: false
            }]
        );
    }

    #[test]
    fn a_child_exiting_before_it_was_ready_fails_the_start() {
        let topology = cooperative();
        let order = topology.start_order(true);
        let mut p = Policy::new(&topology, true, limits());
        p.start(0);
        p.step(MS, Observed::Ready(order[0].clone()));
        assert_eq!(
            p.step(2 * MS, Observed::Exited(order[1].clone())),
            [Action::Abort(StartFailure::Exited(order[1].clone()))]
        );
        assert!(p.finished());
        assert!(p.step(3 * MS, Observed::Time).is_empty());
    }

    #[test]
    fn a_child_not_ready_in_time_or_a_stop_while_starting_fails_the_start() {
        let topology = cooperative();
        let order = topology.start_order(false);
        let mut p = Policy::new(&topology, false, limits());
        assert_eq!(p.start(0), [Action::Spawn(Role::Coordinator)]);
        assert!(p.step(ns(READY_TIMEOUT), Observed::Time).is_empty());
        assert_eq!(
            p.step(ns(READY_TIMEOUT) + 1, Observed::Time),
            [Action::Abort(StartFailure::NotReady(order[0].clone()))]
        );
        let mut p = Policy::new(&topology, false, limits());
        p.start(0);
        p.step(0, Observed::Ready(order[0].clone()));
        assert_eq!(
            p.step(MS, Observed::StopRequested),
            [Action::Abort(StartFailure::NotReady(order[1].clone()))]
        );
    }
}
