//! Fault injection (`--inject`): the faults, when they fire, and what came of them (ticks
//! until the stack noticed and until every affected robot was held, the time until the
//! process was back, the grasp stress meanwhile). Pure: the wiring sends the signals and
//! reports what it saw with the time (monotonic ns, the clock of the plant's stamps).

use std::collections::BTreeMap;
use std::time::Duration;

use tandem_messages::{PlantState, RobotState, Role};
use tandem_missions::ConfigError;
use tandem_runfiles::{FaultKind, FaultReport};
use tandem_runtime::Topology;

/// An `--inject` that is no fault of this run.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InjectError {
    /// Not `KIND:PROCESS@T` nor `stop:PROCESS@T+D`.
    #[error(
        "expected KIND:PROCESS@SECONDS (kill, crashloop) or stop:PROCESS@SECONDS+SECONDS, \
         e.g. kill:controller.left@4.0 or stop:coordinator@5.0+0.3"
    )]
    Syntax { spec: String },
    /// The target does not run.
    #[error("no process `{target}` in this run (processes: {processes})")]
    NoProcess {
        spec: String,
        target: String,
        processes: String,
    },
    /// A time the mission never reaches, or a stop longer than the mission.
    #[error("{what} is {value} s: expected 0 to {max_s} s (the mission's max_time_s)")]
    Time {
        spec: String,
        what: &'static str,
        value: f64,
        max_s: f64,
    },
}

impl InjectError {
    /// The `--inject` value at fault.
    pub fn spec(&self) -> &str {
        match self {
            Self::Syntax { spec } | Self::NoProcess { spec, .. } | Self::Time { spec, .. } => spec,
        }
    }
}

impl From<InjectError> for ConfigError {
    /// A config error of the flag (exit 2): `--inject: SPEC: what is wrong`.
    fn from(e: InjectError) -> Self {
        ConfigError {
            file: "--inject".into(),
            line: 0,
            column: 0,
            key: e.spec().to_string(),
            message: e.to_string(),
        }
    }
}

/// One fault to inject.
#[derive(Clone, Debug, PartialEq)]
pub struct Fault {
    pub kind: FaultKind,
    pub target: Role,
    /// When, in simulated time (s).
    pub at_s: f64,
    /// `stop`: wall time between SIGSTOP and SIGCONT.
    pub stop_for: Option<Duration>,
}

impl Fault {
    /// Parses `kill:PROCESS@T`, `stop:PROCESS@T+D` or `crashloop:PROCESS@T`, for a run of
    /// `processes` that lasts at most `max_time_s`: the time within it, a stop no longer.
    pub fn parse(spec: &str, processes: &[Role], max_time_s: f64) -> Result<Self, InjectError> {
        let bad = || InjectError::Syntax {
            spec: spec.to_string(),
        };
        let within = |what, text: &str| {
            let value: f64 = text.parse().map_err(|_| bad())?;
            if value.is_finite() && (0.0..=max_time_s).contains(&value) {
                return Ok(value);
            }
            Err(InjectError::Time {
                spec: spec.to_string(),
                what,
                value,
                max_s: max_time_s,
            })
        };
        let (kind, rest) = spec.split_once(':').ok_or_else(bad)?;
        let (target, at) = rest.split_once('@').ok_or_else(bad)?;
        let (kind, at, stop_for) = match (kind, at.split_once('+')) {
            ("stop", Some((at, d))) => {
                let d = within("the stop", d)?;
                (FaultKind::Stop, at, Some(Duration::from_secs_f64(d)))
            }
            ("kill", None) => (FaultKind::Kill, at, None),
            ("crashloop", None) => (FaultKind::Crashloop, at, None),
            _ => return Err(bad()),
        };
        let Some(target) = processes.iter().find(|p| p.to_string() == target) else {
            return Err(InjectError::NoProcess {
                spec: spec.to_string(),
                target: target.to_string(),
                processes: processes
                    .iter()
                    .map(Role::to_string)
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        };
        let at_s = within("the time", at)?;
        Ok(Self {
            kind,
            target: target.clone(),
            at_s,
            stop_for,
        })
    }
}

/// A signal the wiring sends to a fault's target.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    Kill,
    Stop,
    Continue,
}

/// What the run showed since the last look.
#[derive(Clone, Copy, Debug)]
pub struct Seen<'a> {
    /// Now (monotonic ns).
    pub now_ns: u64,
    /// The plant's newest state.
    pub state: Option<&'a PlantState>,
    /// The states of the last look, oldest first.
    pub new_states: &'a [PlantState],
    /// Fault events of the last look: (stamp, tick).
    pub new_faults: &'a [(u64, u64)],
    /// The processes that reported ready in the last look.
    pub ready: &'a [Role],
    /// When each process was last heard from (ns).
    pub heard: &'a BTreeMap<Role, u64>,
}

/// One fault and what came of it.
#[derive(Clone, Debug)]
struct Tracked {
    fault: Fault,
    /// When it fired (ns).
    done_ns: Option<u64>,
    continued: bool,
    /// The plant's tick at the fault.
    fault_tick: Option<u64>,
    /// The plant's tick when the stack first noticed (a fault event, or the exit).
    detected_tick: Option<u64>,
    /// The newest tick the plant reached during the outage.
    outage_tick: Option<u64>,
    /// The robots the fault concerns (set when it fires): its own robots, every arm while
    /// the object is held; none for the logger.
    affected: Vec<usize>,
    restart_ms: Option<f64>,
    ticks_until_held: Option<u64>,
    max_stress_m: f64,
    /// The largest internal force on the object meanwhile (N), and whether the plant
    /// measures forces at all (a physics engine's state in its states).
    max_force_n: f64,
    forces: bool,
}

/// The faults of a run, fired and followed.
#[derive(Clone, Debug)]
pub struct Injections {
    faults: Vec<Tracked>,
    topology: Topology,
}

/// Held by the plant, or not moving: a physics plant's held arm still has a measured
/// velocity (its servo settling), the kinematic plant's is exactly zero.
fn at_rest(r: &RobotState) -> bool {
    r.held != 0 || r.qdot.iter().chain(&r.vehicle_velocity).all(|v| *v == 0.0)
}

impl Injections {
    /// The `faults` of a run of `topology`, none fired yet.
    pub fn new(faults: Vec<Fault>, topology: &Topology) -> Self {
        Self {
            faults: faults
                .into_iter()
                .map(|fault| Tracked {
                    fault,
                    done_ns: None,
                    continued: false,
                    fault_tick: None,
                    detected_tick: None,
                    outage_tick: None,
                    affected: Vec::new(),
                    restart_ms: None,
                    ticks_until_held: None,
                    max_stress_m: 0.0,
                    max_force_n: 0.0,
                    forces: false,
                })
                .collect(),
            topology: topology.clone(),
        }
    }

    /// Fires due faults and follows their effect; the signals to send, in order.
    pub fn step(&mut self, seen: &Seen) -> Vec<(Role, Signal)> {
        let mut out = Vec::new();
        let Some(state) = seen.state else {
            return out;
        };
        for f in &mut self.faults {
            if let Some(at) = f.done_ns {
                if f.follow(at, state, seen) {
                    out.push((f.fault.target.clone(), Signal::Continue));
                }
            } else if state.time_s >= f.fault.at_s {
                let signal = if f.fault.kind == FaultKind::Stop {
                    Signal::Stop
                } else {
                    Signal::Kill
                };
                out.push((f.fault.target.clone(), signal));
                // The tick counts from the plant's side: the first state stamped after the
                // fault (the supervisor polls, its newest state may be old).
                f.done_ns = Some(seen.now_ns);
                f.affected = affected(&f.fault.target, state, &self.topology);
            }
            // A crash loop: kill the target again as soon as it is back.
            if f.fault.kind == FaultKind::Crashloop
                && f.done_ns.is_some()
                && seen.ready.contains(&f.fault.target)
            {
                out.push((f.fault.target.clone(), Signal::Kill));
            }
        }
        out
    }

    /// `target` exited at the plant's `tick`: a fault still in its outage is noticed.
    pub fn exited(&mut self, target: &Role, tick: u64) {
        for f in self.faults.iter_mut().filter(|f| f.fault.target == *target) {
            // Only a fault still in its outage: an earlier one is over.
            if f.done_ns.is_some() && f.restart_ms.is_none() && f.detected_tick.is_none() {
                f.detected_tick = Some(tick);
            }
        }
    }

    /// What came of each fault, in `--inject` order.
    pub fn reports(&self, mission_completed: bool) -> Vec<FaultReport> {
        self.faults
            .iter()
            .map(|f| FaultReport {
                kind: f.fault.kind,
                target: f.fault.target.clone(),
                at_s: f.fault.at_s,
                ticks_until_detected: f
                    .detected_tick
                    .zip(f.fault_tick)
                    .map(|(d, t)| d.saturating_sub(t)),
                ticks_until_held: f.ticks_until_held,
                restart_ms: f.restart_ms,
                max_grasp_stress_m: f.max_stress_m,
                max_internal_force_n: f.forces.then_some(f.max_force_n),
                mission_completed,
            })
            .collect()
    }
}

/// The robots a fault on `target` concerns: every robot for the plant, every arm while the
/// object is held, else the target's own robots (none for the logger and the coordinator).
fn affected(target: &Role, state: &PlantState, topology: &Topology) -> Vec<usize> {
    let all: Vec<usize> = (0..state.robot_count as usize).collect();
    let held_object = state.object.attached != 0;
    match target {
        Role::Logger => Vec::new(),
        Role::Plant => all,
        _ if held_object => all,
        Role::Coordinator => Vec::new(),
        other => topology.robots_of(other),
    }
}

impl Tracked {
    /// Follows a fault that fired at `at` (ns); true when its target is to be continued
    /// (SIGCONT) now.
    fn follow(&mut self, at: u64, state: &PlantState, seen: &Seen) -> bool {
        let elapsed = Duration::from_nanos(seen.now_ns.saturating_sub(at));
        let mut cont = false;
        if let Some(d) = self.fault.stop_for {
            if !self.continued && elapsed >= d {
                cont = true;
                self.continued = true;
            }
        }
        // Noticed: a fault event during the outage (a later one belongs to something else).
        if self.detected_tick.is_none() && self.restart_ms.is_none() {
            if let Some((_, t)) = seen.new_faults.iter().find(|(ns, _)| *ns >= at) {
                self.detected_tick = Some(*t);
            }
        }
        // Back: restarted (after a kill, or a hang kill), or heard from after SIGCONT.
        let stopped_until = at.saturating_add(
            u64::try_from(self.fault.stop_for.unwrap_or_default().as_nanos()).unwrap_or(u64::MAX),
        );
        let back = seen.ready.contains(&self.fault.target)
            || (self.continued
                && seen
                    .heard
                    .get(&self.fault.target)
                    .is_some_and(|h| *h > stopped_until));
        if self.restart_ms.is_none() && back {
            self.restart_ms = Some(elapsed.as_secs_f64() * 1e3);
            // Lockstep: the plant waited for the process, so the world stood still (at most
            // the tick in progress was finished).
            if self.ticks_until_held.is_none() && !self.affected.is_empty() {
                self.ticks_until_held = match (self.fault_tick, self.outage_tick) {
                    (_, None) => Some(0), // not a single state meanwhile
                    (Some(f), Some(m)) if m <= f + 1 => Some(m - f),
                    _ => None,
                };
            }
        }
        self.outage(at, seen.new_states);
        // During the outage and a second of recovery.
        if self
            .restart_ms
            .is_none_or(|ms| elapsed.as_secs_f64() < ms / 1e3 + 1.0)
        {
            self.max_stress_m = self.max_stress_m.max(state.object.stress_position_m);
            self.max_force_n = self.max_force_n.max(state.grasp_force.internal_n);
            self.forces |= state.physics.len > 0;
        }
        cont
    }

    /// The plant's states since the fault: its tick, the outage's newest tick, and when
    /// every affected robot was at rest.
    fn outage(&mut self, at: u64, new_states: &[PlantState]) {
        for s in new_states {
            if s.header.stamp_ns < at {
                continue;
            }
            // The plant's own fault: its first state after it is the one it resumes from
            // (or continues with).
            let own = self.fault.target == Role::Plant;
            let tick = *self.fault_tick.get_or_insert(if own {
                s.header.tick
            } else {
                s.header.tick.saturating_sub(1)
            });
            if self.restart_ms.is_none() {
                self.outage_tick = Some(self.outage_tick.unwrap_or(0).max(s.header.tick));
            }
            // Every affected robot at zero velocity, during the outage.
            if self.ticks_until_held.is_none()
                && self.restart_ms.is_none()
                && !self.affected.is_empty()
                && (own || self.affected.iter().all(|&r| at_rest(&s.robots[r])))
            {
                self.ticks_until_held = Some(s.header.tick.saturating_sub(tick));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_testkit::WithHeader;

    const MS: u64 = 1_000_000;

    fn topology() -> Topology {
        Topology::of(&tandem_testkit::mission("cooperative"))
    }

    fn processes() -> Vec<Role> {
        topology().start_order(true)
    }

    fn left() -> Role {
        Role::controller("left")
    }

    /// A state of two moving robots at `tick` (1 ms ticks), stamped `stamp_ns`.
    fn state(tick: u64, stamp_ns: u64, held_object: bool) -> PlantState {
        let mut s = PlantState {
            robot_count: 2,
            time_s: tick as f64 * 1e-3,
            ..tandem_testkit::state(tick).with_stamp_ns(stamp_ns)
        };
        s.object.attached = u8::from(held_object);
        for r in &mut s.robots[..2] {
            r.qdot[0] = 0.1;
        }
        s
    }

    /// What the wiring would show: the newest state stays until a newer one comes.
    struct World {
        state: Option<PlantState>,
        heard: BTreeMap<Role, u64>,
        ready: Vec<Role>,
        faults: Vec<(u64, u64)>,
    }

    impl World {
        fn new() -> Self {
            Self {
                state: None,
                heard: BTreeMap::new(),
                ready: Vec::new(),
                faults: Vec::new(),
            }
        }

        fn look(
            &mut self,
            inj: &mut Injections,
            now_ns: u64,
            states: &[PlantState],
        ) -> Vec<(Role, Signal)> {
            if let Some(s) = states.last() {
                self.state = Some(*s);
            }
            inj.step(&Seen {
                now_ns,
                state: self.state.as_ref(),
                new_states: states,
                new_faults: &self.faults,
                ready: &self.ready,
                heard: &self.heard,
            })
        }
    }

    #[test]
    fn faults_parse_with_their_kind_target_and_times() {
        let p = processes();
        let f = Fault::parse("kill:controller.left@4.0", &p, 12.0).unwrap();
        assert_eq!(
            (f.kind, &f.target, f.at_s, f.stop_for),
            (FaultKind::Kill, &left(), 4.0, None)
        );
        let f = Fault::parse("stop:coordinator@5.0+0.3", &p, 12.0).unwrap();
        assert_eq!(f.kind, FaultKind::Stop);
        assert_eq!(f.stop_for, Some(Duration::from_millis(300)));
        assert_eq!(
            Fault::parse("crashloop:plant@1", &p, 12.0).unwrap().kind,
            FaultKind::Crashloop
        );
        let syntax = "expected KIND:PROCESS@SECONDS (kill, crashloop) or \
             stop:PROCESS@SECONDS+SECONDS, e.g. kill:controller.left@4.0 or stop:coordinator@5.0+0.3";
        for bad in [
            "kill",
            "kill:plant",
            "kill:plant@x",
            "stop:plant@1",
            "kill:plant@1+2",
            "boom:plant@1",
        ] {
            let e = ConfigError::from(Fault::parse(bad, &p, 12.0).unwrap_err()).to_string();
            assert_eq!(e, format!("--inject: {bad}: {syntax}"));
        }
        assert_eq!(
            Fault::parse("kill:controller.up@1", &p, 12.0)
                .unwrap_err()
                .to_string(),
            "no process `controller.up` in this run (processes: \
             logger, coordinator, controller.left, controller.right, plant)"
        );
        for (bad, what) in [
            ("kill:plant@-3", "the time is -3 s"),
            ("kill:plant@1e9", "the time is 1000000000 s"),
            ("kill:plant@NaN", "the time is NaN s"),
            ("stop:plant@1+-1", "the stop is -1 s"),
            (
                "stop:plant@1+1e30",
                "the stop is 1000000000000000000000000000000 s",
            ),
        ] {
            let e = Fault::parse(bad, &p, 12.0).unwrap_err().to_string();
            assert_eq!(
                e,
                format!("{what}: expected 0 to 12 s (the mission's max_time_s)")
            );
        }
    }

    #[test]
    fn a_kill_fires_at_its_time_and_is_followed_until_the_target_is_back() {
        let t = topology();
        let mut inj = Injections::new(
            vec![Fault::parse("kill:controller.left@0.0045", &processes(), 12.0).unwrap()],
            &t,
        );
        let mut w = World::new();
        // Before its time: nothing; no state at all: nothing.
        assert!(w.look(&mut inj, 0, &[]).is_empty());
        assert!(w.look(&mut inj, MS, &[state(4, MS, false)]).is_empty());
        assert_eq!(
            w.look(&mut inj, 10 * MS, &[state(5, 5 * MS, false)]),
            [(left(), Signal::Kill)]
        );
        // The plant's states after the fault: 6 is the fault's tick + 1, the left arm is
        // at rest (held) at tick 8.
        let mut held = state(8, 14 * MS, false);
        held.robots[0].qdot = [0.0; 7];
        w.faults = vec![(13 * MS, 7)];
        w.look(
            &mut inj,
            15 * MS,
            &[state(6, 11 * MS, false), state(7, 12 * MS, false), held],
        );
        w.faults.clear();
        w.ready = vec![left()];
        w.look(&mut inj, 30 * MS, &[state(9, 16 * MS, true)]);
        let r = &inj.reports(true)[0];
        assert_eq!(r.ticks_until_detected, Some(2)); // fault event at 7, fault tick 5
        assert_eq!(r.ticks_until_held, Some(3));
        assert_eq!(r.restart_ms, Some(20.0));
        assert!(r.mission_completed);
        // Fired once.
        assert!(w
            .look(&mut inj, 40 * MS, &[state(10, 40 * MS, true)])
            .is_empty());
    }

    #[test]
    fn an_exit_during_the_outage_is_its_detection_a_later_one_is_not() {
        let t = topology();
        let mut inj = Injections::new(
            vec![Fault::parse("kill:coordinator@0", &processes(), 12.0).unwrap()],
            &t,
        );
        let mut w = World::new();
        inj.exited(&Role::Coordinator, 1); // before the fault: nothing
        w.look(&mut inj, MS, &[state(3, MS, false)]);
        w.look(&mut inj, 2 * MS, &[state(4, 2 * MS, false)]);
        inj.exited(&Role::Coordinator, 6);
        inj.exited(&Role::Coordinator, 9);
        let r = &inj.reports(false)[0];
        assert_eq!(r.ticks_until_detected, Some(3)); // fault tick 3 (first state after it is 4)
                                                     // The coordinator concerns no robot while the object is free: no hold to measure.
        assert_eq!(r.ticks_until_held, None);
    }

    #[test]
    fn a_stop_is_continued_after_its_duration_and_back_when_heard_from_after_it() {
        let t = topology();
        let mut inj = Injections::new(
            vec![Fault::parse("stop:controller.left@0+0.05", &processes(), 12.0).unwrap()],
            &t,
        );
        let mut w = World::new();
        assert_eq!(
            w.look(&mut inj, MS, &[state(1, MS, false)]),
            [(left(), Signal::Stop)]
        );
        assert!(w.look(&mut inj, 50 * MS, &[]).is_empty());
        assert_eq!(w.look(&mut inj, 51 * MS, &[]), [(left(), Signal::Continue)]);
        // Heard from before it was continued does not count.
        w.heard.insert(left(), 40 * MS);
        w.look(&mut inj, 52 * MS, &[]);
        assert_eq!(inj.reports(true)[0].restart_ms, None);
        w.heard.insert(left(), 60 * MS);
        w.look(&mut inj, 61 * MS, &[]);
        assert_eq!(inj.reports(true)[0].restart_ms, Some(60.0));
        assert!(
            w.look(&mut inj, 2000 * MS, &[]).is_empty(),
            "continued once"
        );
    }

    #[test]
    fn a_crash_loop_kills_its_target_at_every_restart() {
        let t = topology();
        let mut inj = Injections::new(
            vec![Fault::parse("crashloop:logger@0", &processes(), 12.0).unwrap()],
            &t,
        );
        let mut w = World::new();
        assert_eq!(
            w.look(&mut inj, MS, &[state(1, MS, false)]),
            [(Role::Logger, Signal::Kill)]
        );
        for i in 2..5 {
            w.ready = vec![Role::Logger];
            assert_eq!(
                w.look(&mut inj, i * MS, &[]),
                [(Role::Logger, Signal::Kill)]
            );
            w.ready.clear();
            assert!(w.look(&mut inj, i * MS, &[]).is_empty());
        }
    }

    #[test]
    fn the_grasp_stress_is_followed_during_the_outage_and_a_second_after() {
        let t = topology();
        let mut inj = Injections::new(
            vec![Fault::parse("kill:plant@0", &processes(), 12.0).unwrap()],
            &t,
        );
        let mut w = World::new();
        w.look(&mut inj, 0, &[state(1, 0, true)]);
        let stressed = |m: f64, stamp: u64| {
            let mut s = state(2, stamp, true);
            s.object.stress_position_m = m;
            s
        };
        w.look(&mut inj, 10 * MS, &[stressed(1e-4, 5 * MS)]);
        w.ready = vec![Role::Plant];
        w.look(&mut inj, 100 * MS, &[]);
        w.ready.clear();
        w.look(&mut inj, 900 * MS, &[stressed(3e-4, 900 * MS)]);
        w.look(&mut inj, 1200 * MS, &[stressed(9e-4, 1200 * MS)]);
        let r = &inj.reports(true)[0];
        assert_eq!(r.restart_ms, Some(100.0));
        assert_eq!(r.max_grasp_stress_m, 3e-4);
        // The plant's own fault: held from its first state after it.
        assert_eq!(r.ticks_until_held, Some(0));
    }

    #[test]
    fn a_fault_concerns_its_robots_or_both_arms_while_the_object_is_held() {
        let t = topology();
        let free = state(0, 0, false);
        let held = state(0, 0, true);
        assert_eq!(affected(&left(), &free, &t), [0]);
        assert_eq!(affected(&Role::controller("right"), &free, &t), [1]);
        assert_eq!(affected(&left(), &held, &t), [0, 1]);
        assert_eq!(affected(&Role::Coordinator, &held, &t), [0, 1]);
        assert!(affected(&Role::Coordinator, &free, &t).is_empty());
        assert!(affected(&Role::Logger, &held, &t).is_empty());
        assert_eq!(affected(&Role::Plant, &free, &t), [0, 1]);
    }
}
