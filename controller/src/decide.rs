//! The controller process's decisions, each a small pure type: which phase a tick runs
//! in, which coordinator answer it takes (and when it gives up), when the plant counts as
//! silent, and which plant states count at all.

use tandem_messages::{CoopVelocity, MissionPhase, PlantState};
use tandem_missions::phase::phase_of_state;

/// Phases kept by tick for lockstep (a restart may find the owner a tick ahead).
const RECENT: usize = 4;

/// The mission phase of a tick, from the phases the owner sent.
///
/// Lockstep runs tick `k` in the phase stamped `k` (which need not be the newest); real
/// time runs in the newest, or, until the owner's first phase arrives, in the phase the
/// plant followed in the first state it ran on.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTrack {
    recent: [Option<MissionPhase>; RECENT],
    current: Option<MissionPhase>,
}

impl PhaseTrack {
    /// Takes in a phase from the owner.
    pub fn put(&mut self, p: &MissionPhase) {
        self.recent[(p.header.tick % RECENT as u64) as usize] = Some(*p);
        if self
            .current
            .is_none_or(|old| p.header.tick >= old.header.tick)
        {
            self.current = Some(*p);
        }
    }

    /// Lockstep: the phase of tick `k`, if it is in (else it is on its way).
    pub fn lockstep(&mut self, k: u64) -> Option<MissionPhase> {
        if let Some(p) = self.recent[(k % RECENT as u64) as usize] {
            if p.header.tick == k {
                self.current = Some(p);
            }
        }
        self.current.filter(|p| p.header.tick == k)
    }

    /// Real time: the newest phase; before the owner's first, the plant's in `state` (kept
    /// until the owner sends one at least as new).
    pub fn realtime(&mut self, state: &PlantState) -> MissionPhase {
        *self.current.get_or_insert_with(|| phase_of_state(state))
    }
}

/// Whether the coordinator's answer stamped `answer_tick` serves a controller at tick `k`:
/// only the answer of `k` itself, in both modes (the coordinator pairs only requests of one
/// tick, so an answer is computed from the very state this arm's request was).
pub fn accepts_answer(k: u64, answer_tick: u64) -> bool {
    answer_tick == k
}

/// Answers that arrive while no tick waits (kept for the next wait, newest last).
const PENDING: usize = 8;

/// Where a wait for the coordinator's answer stands.
// The answer by value: boxing it would allocate once per cooperative tick.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CoopPoll {
    /// No tick is waiting.
    Idle,
    /// Still waiting for an answer of tick `k`.
    Waiting(u64),
    /// The wait of tick `k` is over: the answer to use (invalid after giving up).
    Answered(u64, CoopVelocity),
}

/// A controller's wait for the coordinator's answer to its requests of one tick.
///
/// Lockstep waits as long as it takes. Real time gives up with an invalid answer (the arm
/// holds) once more than `limit_ns` passed since the requests went out, or as soon as a
/// state of a newer tick came: the other arms work on that one now, and the coordinator
/// will answer it, not this one. Answers that come while no tick waits are kept for the
/// next wait, as an inbox would.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoopWait {
    realtime: bool,
    limit_ns: u64,
    /// The tick waiting and when its requests went out.
    waiting: Option<(u64, u64)>,
    found: Option<CoopVelocity>,
    pending: [Option<CoopVelocity>; PENDING],
    next: usize,
}

impl CoopWait {
    /// A wait that gives up after `limit_ns` in real time.
    pub fn new(realtime: bool, limit_ns: u64) -> Self {
        Self {
            realtime,
            limit_ns,
            waiting: None,
            found: None,
            pending: [None; PENDING],
            next: 0,
        }
    }

    /// Whether a tick waits.
    pub fn waiting(&self) -> bool {
        self.waiting.is_some()
    }

    /// Takes in an answer of the coordinator: the newest acceptable one counts.
    pub fn put(&mut self, answer: &CoopVelocity) {
        match self.waiting {
            Some((k, _)) => {
                if accepts_answer(k, answer.header.tick) {
                    self.found = Some(*answer);
                }
            }
            None => {
                self.pending[self.next] = Some(*answer);
                self.next = (self.next + 1) % PENDING;
            }
        }
    }

    /// Tick `k` sent its requests at `now_ns`: wait for its answer (one that came early
    /// counts).
    pub fn begin(&mut self, k: u64, now_ns: u64) {
        self.waiting = Some((k, now_ns));
        self.found = None;
        let (older, newer) = self.pending.split_at_mut(self.next);
        for slot in newer.iter_mut().chain(older.iter_mut()) {
            if let Some(a) = slot.take() {
                if accepts_answer(k, a.header.tick) {
                    self.found = Some(a);
                }
            }
        }
        self.next = 0;
    }

    /// At `now_ns`, with the newest state at `state_tick`: the answer, the invalid one
    /// after the limit or once a newer state came (real time), or still waiting. An
    /// answered wait is over.
    pub fn poll(&mut self, now_ns: u64, state_tick: u64) -> CoopPoll {
        let Some((k, since)) = self.waiting else {
            return CoopPoll::Idle;
        };
        if let Some(a) = self.found.take() {
            self.waiting = None;
            return CoopPoll::Answered(k, a);
        }
        let timed_out = now_ns.saturating_sub(since) > self.limit_ns;
        if self.realtime && (timed_out || state_tick > k) {
            self.waiting = None;
            return CoopPoll::Answered(k, CoopVelocity::default());
        }
        CoopPoll::Waiting(k)
    }

    /// The end of the run: the answer if it came, else the invalid one.
    pub fn give_up(&mut self) -> CoopPoll {
        match self.waiting.take() {
            Some((k, _)) => CoopPoll::Answered(k, self.found.take().unwrap_or_default()),
            None => CoopPoll::Idle,
        }
    }
}

/// One fault event per outage of the coordinator: once `limit` ticks in a row went
/// without a valid answer (a single late tick is no outage: its arms are just held).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Outage {
    limit: u64,
    missed: u64,
}

impl Outage {
    /// An outage is `limit` ticks in a row without an answer (at least one).
    pub fn new(limit: u64) -> Self {
        Self {
            limit: limit.max(1),
            missed: 0,
        }
    }

    /// Takes in whether this tick's answer was valid; true when an outage starts.
    pub fn answer(&mut self, valid: bool) -> bool {
        self.missed = if valid { 0 } else { self.missed + 1 };
        self.missed == self.limit
    }
}

/// Real time: the plant counts as silent when no state came for more than `limit_ns`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StaleWatch {
    limit_ns: u64,
    last_ns: u64,
    reported: bool,
}

impl StaleWatch {
    /// A watch started at `now_ns`.
    pub fn new(limit_ns: u64, now_ns: u64) -> Self {
        Self {
            limit_ns,
            last_ns: now_ns,
            reported: false,
        }
    }

    /// A state came at `now_ns`.
    pub fn fresh(&mut self, now_ns: u64) {
        self.last_ns = now_ns;
        self.reported = false;
    }

    /// True once per silence, as soon as it is longer than the limit.
    pub fn due(&mut self, now_ns: u64) -> bool {
        if self.reported || now_ns.saturating_sub(self.last_ns) <= self.limit_ns {
            return false;
        }
        self.reported = true;
        true
    }
}

/// Plant states of a plant restarted since are newer than anything of the dead one: a
/// state of an earlier epoch than one seen is dropped (the protocol's one epoch rule).
pub type EpochFilter = tandem_messages::protocol::NewestEpoch;

#[cfg(test)]
mod tests {
    use super::*;

    /// The phase of `action`, stamped `tick`.
    fn phase(tick: u64, action: u32) -> MissionPhase {
        MissionPhase {
            action,
            ..tandem_testkit::phase(tick)
        }
    }

    fn answer(tick: u64) -> CoopVelocity {
        let mut a = CoopVelocity {
            valid: 1,
            ..CoopVelocity::default()
        };
        a.header.tick = tick;
        a
    }

    #[test]
    fn lockstep_runs_a_tick_in_the_phase_of_that_tick_not_the_newest() {
        let mut t = PhaseTrack::default();
        assert_eq!(t.lockstep(5), None);
        t.put(&phase(5, 1));
        t.put(&phase(6, 2));
        assert_eq!(t.lockstep(5).map(|p| p.action), Some(1));
        assert_eq!(t.lockstep(7), None, "the phase of 7 is on its way");
        t.put(&phase(7, 3));
        assert_eq!(t.lockstep(7).map(|p| p.action), Some(3));
        // Overwritten in the ring by a tick four later: not the phase of 5 any more.
        t.put(&phase(9, 4));
        assert_eq!(t.lockstep(5), None);
    }

    #[test]
    fn real_time_runs_in_the_newest_phase_or_the_plants_until_the_owners_comes() {
        let mut state = PlantState::default();
        state.header.tick = 100;
        state.phase.action = 2;
        let mut t = PhaseTrack::default();
        let p = t.realtime(&state);
        assert_eq!((p.header.tick, p.action), (100, 2));
        // Kept: a later state does not replace it.
        state.header.tick = 101;
        state.phase.action = 0;
        assert_eq!(t.realtime(&state).action, 2);
        // An owner's phase older than it does not count, a newer one does.
        t.put(&phase(99, 5));
        assert_eq!(t.realtime(&state).action, 2);
        t.put(&phase(102, 3));
        t.put(&phase(101, 1));
        assert_eq!(t.realtime(&state).action, 3, "the newest");
    }

    #[test]
    fn answers_count_for_their_own_tick_only() {
        assert!(accepts_answer(10, 10));
        assert!(
            !accepts_answer(10, 11),
            "a newer tick's answer: other states"
        );
        assert!(!accepts_answer(10, 9), "never an older tick's answer");
    }

    #[test]
    fn lockstep_waits_as_long_as_it_takes_for_the_answer_of_its_tick() {
        let mut w = CoopWait::new(false, 3);
        assert_eq!(w.poll(0, 4), CoopPoll::Idle);
        w.begin(4, 0);
        w.put(&answer(3));
        w.put(&answer(5));
        assert_eq!(
            w.poll(1_000_000_000, 5),
            CoopPoll::Waiting(4),
            "never gives up"
        );
        w.put(&answer(4));
        assert_eq!(w.poll(2_000_000_000, 5), CoopPoll::Answered(4, answer(4)));
        assert!(!w.waiting());
    }

    #[test]
    fn real_time_gives_up_after_the_limit_with_an_invalid_answer() {
        let mut w = CoopWait::new(true, 3_000_000);
        w.begin(7, 1_000_000);
        assert_eq!(w.poll(4_000_000, 7), CoopPoll::Waiting(7), "at the limit");
        match w.poll(4_000_001, 7) {
            CoopPoll::Answered(7, a) => assert_eq!(a.valid, 0),
            other => panic!("{other:?}"),
        }
        assert_eq!(w.poll(5_000_000, 7), CoopPoll::Idle);
    }

    #[test]
    fn real_time_gives_up_as_soon_as_a_newer_state_came_unless_the_answer_is_in() {
        let mut w = CoopWait::new(true, 3_000_000);
        w.begin(7, 0);
        match w.poll(1, 8) {
            CoopPoll::Answered(7, a) => assert_eq!(a.valid, 0, "tick 8 is the one now"),
            other => panic!("{other:?}"),
        }
        w.begin(9, 0);
        w.put(&answer(9));
        assert_eq!(
            w.poll(1, 10),
            CoopPoll::Answered(9, answer(9)),
            "it came in time"
        );
    }

    #[test]
    fn an_answer_that_came_before_the_wait_counts_if_it_is_of_the_tick() {
        let mut w = CoopWait::new(true, 3);
        for t in [5, 8, 7, 6] {
            w.put(&answer(t));
        }
        w.begin(7, 0);
        assert_eq!(w.poll(0, 7), CoopPoll::Answered(7, answer(7)));
        // Used up: the next wait starts afresh.
        w.begin(8, 0);
        assert_eq!(w.poll(0, 8), CoopPoll::Waiting(8));
        assert_eq!(w.give_up(), CoopPoll::Answered(8, CoopVelocity::default()));
    }

    #[test]
    fn an_outage_is_reported_once() {
        let mut o = Outage::new(2);
        let reports: Vec<bool> = [true, false, true, false, false, false, true, false, false]
            .into_iter()
            .map(|valid| o.answer(valid))
            .collect();
        assert_eq!(
            reports,
            [false, false, false, false, true, false, false, false, true],
            "one missed tick is no outage; two in a row are, once"
        );
    }

    #[test]
    fn a_silent_plant_is_reported_once_per_silence() {
        let mut w = StaleWatch::new(5, 0);
        assert!(!w.due(5), "at the limit");
        assert!(w.due(6));
        assert!(!w.due(100), "once");
        w.fresh(100);
        assert!(!w.due(104));
        assert!(w.due(106), "a new silence");
    }

    #[test]
    fn states_of_an_earlier_plant_epoch_are_dropped() {
        let mut f = EpochFilter::default();
        assert!(f.admits(1));
        assert!(f.admits(1));
        assert!(f.admits(3), "a restarted plant");
        assert!(!f.admits(1), "the dead plant's late state");
        assert!(f.admits(3));
    }
}
