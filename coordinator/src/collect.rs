//! The coordinator process's decisions, each a small pure type: which requests pair into
//! one answer, and which ticks have every controller's status (the next phase).
//!
//! Messages are kept by tick in small rings: no allocation per tick.

use tandem_messages::protocol::{PairingWindow, REQUEST_WINDOW};
use tandem_messages::{ControllerStatus, CoopRequest, MissionPhase, PlantState, MAX_ROBOTS};
use tandem_missions::phase::{phase_of_state, Sequencer};
use tandem_missions::{Mission, Outcome};

/// Ticks kept (requests and statuses may arrive a few ticks apart).
pub const RING: usize = 8;

/// The messages of one tick, one per sender.
#[derive(Clone, Copy, Debug)]
pub struct Slot<T: Copy + Default> {
    /// The tick (`u64::MAX`: none yet).
    pub tick: u64,
    items: [T; MAX_ROBOTS],
    have: [bool; MAX_ROBOTS],
    count: usize,
}

impl<T: Copy + Default> Default for Slot<T> {
    fn default() -> Self {
        Self {
            tick: u64::MAX,
            items: [T::default(); MAX_ROBOTS],
            have: [false; MAX_ROBOTS],
            count: 0,
        }
    }
}

impl<T: Copy + Default> Slot<T> {
    /// Stores `item` from `sender` for `tick`, starting the slot afresh for a new tick.
    pub fn put(&mut self, tick: u64, sender: usize, item: T) {
        if self.tick != tick {
            *self = Self {
                tick,
                ..Self::default()
            };
        }
        if !self.have[sender] {
            self.have[sender] = true;
            self.count += 1;
        }
        self.items[sender] = item;
    }

    /// How many senders' items are in.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The items of the first `n` senders.
    pub fn items(&self, n: usize) -> &[T] {
        &self.items[..n]
    }
}

/// The tick of the oldest slot with all `n` items, newer than `after`.
fn oldest_complete<T: Copy + Default>(
    ring: &[Slot<T>; RING],
    n: usize,
    after: Option<u64>,
) -> Option<u64> {
    ring.iter()
        .filter(|s| s.count == n && after.is_none_or(|a| s.tick > a))
        .map(|s| s.tick)
        .min()
}

/// The arms' cooperation requests, paired into the ticks the coordinator answers.
///
/// Lockstep: a tick with every arm's request of that tick. Real time: the arms' newest
/// requests if they pair within [`REQUEST_WINDOW`], answered as the newest of their ticks,
/// once per newer tick. Never twice for one tick, never an older tick after a newer one.
#[derive(Clone, Debug)]
pub struct RequestPairing {
    arms: usize,
    ring: [Slot<CoopRequest>; RING],
    newest: [Option<CoopRequest>; MAX_ROBOTS],
    answered: Option<u64>,
    window: PairingWindow,
}

impl RequestPairing {
    /// The pairing of `arms` arms (robots `0..arms`).
    pub fn new(arms: usize) -> Self {
        Self {
            arms: arms.min(MAX_ROBOTS),
            ring: [Slot::default(); RING],
            newest: [None; MAX_ROBOTS],
            answered: None,
            window: REQUEST_WINDOW,
        }
    }

    /// Takes in a request (one of an unknown robot is dropped).
    pub fn put(&mut self, r: &CoopRequest) {
        let robot = r.robot as usize;
        if robot >= self.arms {
            return;
        }
        if self.newest[robot].is_none_or(|o| r.header.tick >= o.header.tick) {
            self.newest[robot] = Some(*r);
        }
        self.ring[(r.header.tick % RING as u64) as usize].put(r.header.tick, robot, *r);
    }

    /// The last tick answered.
    pub fn answered(&self) -> Option<u64> {
        self.answered
    }

    /// Lockstep: the oldest tick not answered yet with every arm's request of it (then
    /// counted as answered), and those requests.
    pub fn lockstep(&mut self) -> Option<(u64, &[CoopRequest])> {
        let k = oldest_complete(&self.ring, self.arms, self.answered)?;
        self.answered = Some(k);
        let slot = &mut self.ring[(k % RING as u64) as usize];
        slot.count = 0;
        Some((k, &slot.items[..self.arms]))
    }

    /// Real time: the tick to answer and the requests to answer it with, if every arm's
    /// newest request is in, they pair, and their newest tick is newer than the last
    /// answered. Every request is stamped with that tick.
    pub fn realtime(&mut self) -> Option<(u64, [CoopRequest; MAX_ROBOTS])> {
        let newest = &self.newest[..self.arms];
        if !newest.iter().all(Option::is_some) {
            return None;
        }
        let (lo, hi) = PairingWindow::span(newest.iter().flatten().map(|r| r.header.tick))?;
        if !self.window.pairs(lo, hi) || self.answered.is_some_and(|a| hi <= a) {
            return None;
        }
        let mut reqs = [CoopRequest::default(); MAX_ROBOTS];
        for (slot, r) in reqs.iter_mut().zip(newest.iter().flatten()) {
            *slot = *r;
            slot.header.tick = hi;
        }
        self.answered = Some(hi);
        Some((hi, reqs))
    }
}

/// Folds the tasks' outcomes reported in `statuses` into `outcomes` (by unified task).
pub fn fold_outcomes(outcomes: &mut [Outcome], statuses: &[ControllerStatus]) {
    for st in statuses {
        for t in &st.tasks[..st.task_count as usize] {
            let o = &mut outcomes[t.task as usize];
            o.activation = t.activation;
            o.error = t.error;
            o.angle_error = t.angle_error;
            o.reached = t.reached != 0;
        }
    }
}

/// The mission phase from the controllers' statuses: each tick with every controller's
/// status, oldest first, decides the phase of the next tick.
#[derive(Clone, Debug)]
pub struct PhaseKeeper {
    controllers: usize,
    ring: [Slot<ControllerStatus>; RING],
    sequenced: Option<u64>,
    outcomes: Vec<Outcome>,
    sequencer: Sequencer,
}

impl PhaseKeeper {
    /// The phase of `mission` for `controllers` controllers: from the start, or (a
    /// restart) from the phase the plant followed in its `running` state.
    pub fn new(mission: &Mission, controllers: usize, running: Option<&PlantState>) -> Self {
        Self {
            controllers: controllers.min(MAX_ROBOTS),
            ring: [Slot::default(); RING],
            sequenced: None,
            outcomes: vec![Outcome::default(); mission.tasks.len()],
            sequencer: match running {
                Some(s) => Sequencer::resume(mission, phase_of_state(s)),
                None => Sequencer::new(mission),
            },
        }
    }

    /// The current phase.
    pub fn phase(&self) -> &MissionPhase {
        self.sequencer.phase()
    }

    /// Takes in a controller's status (one of an unknown controller is dropped).
    pub fn put(&mut self, s: &ControllerStatus) {
        let c = s.controller as usize;
        if c < self.controllers {
            self.ring[(s.header.tick % RING as u64) as usize].put(s.header.tick, c, *s);
        }
    }

    /// The phase of tick `k + 1`, `k` the oldest tick not sequenced yet with every
    /// controller's status; stamped `k + 1`.
    pub fn next_phase(&mut self) -> Option<MissionPhase> {
        let k = oldest_complete(&self.ring, self.controllers, self.sequenced)?;
        let slot = &mut self.ring[(k % RING as u64) as usize];
        fold_outcomes(&mut self.outcomes, &slot.items[..self.controllers]);
        slot.count = 0;
        self.sequencer.observe(k, &self.outcomes);
        self.sequenced = Some(k);
        let mut next = *self.sequencer.phase();
        next.header.tick = k + 1;
        Some(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::TaskStatus;

    fn request(robot: u32, tick: u64) -> CoopRequest {
        let mut r = CoopRequest {
            robot,
            ..CoopRequest::default()
        };
        r.header.tick = tick;
        r
    }

    #[test]
    fn a_slot_counts_each_sender_once_and_starts_afresh_for_a_new_tick() {
        let mut s = Slot::<u32>::default();
        s.put(3, 0, 10);
        s.put(3, 0, 11);
        assert_eq!((s.count(), s.items(1)), (1, &[11][..]));
        s.put(3, 1, 20);
        assert_eq!(s.count(), 2);
        s.put(11, 1, 30);
        assert_eq!((s.tick, s.count(), s.items(2)), (11, 1, &[0, 30][..]));
    }

    #[test]
    fn lockstep_answers_a_tick_once_every_arms_request_of_it_is_in() {
        let mut p = RequestPairing::new(2);
        p.put(&request(0, 5));
        p.put(&request(1, 6));
        assert!(p.lockstep().is_none(), "5 and 6 are different ticks");
        p.put(&request(1, 5));
        let (k, reqs) = p.lockstep().unwrap();
        assert_eq!(k, 5);
        assert_eq!(reqs.iter().map(|r| r.robot).collect::<Vec<_>>(), [0, 1]);
        assert!(p.lockstep().is_none(), "never twice");
        // A late duplicate of an answered tick is not answered again.
        p.put(&request(0, 5));
        assert!(p.lockstep().is_none());
        p.put(&request(2, 6));
        assert!(p.lockstep().is_none(), "robot 2 is not an arm");
    }

    #[test]
    fn lockstep_answers_complete_ticks_oldest_first() {
        let mut p = RequestPairing::new(2);
        // 7 and 8 sit at the ring's end and start: 7 first all the same.
        for k in [7, 8] {
            p.put(&request(0, k));
            p.put(&request(1, k));
        }
        assert_eq!(p.lockstep().map(|(k, _)| k), Some(7));
        assert_eq!(p.lockstep().map(|(k, _)| k), Some(8));
        assert_eq!(p.answered(), Some(8));
    }

    #[test]
    fn real_time_pairs_the_newest_requests_within_the_window_once_per_newer_tick() {
        let mut p = RequestPairing::new(2);
        p.put(&request(0, 10));
        assert!(p.realtime().is_none(), "one arm only");
        p.put(&request(1, 10 + REQUEST_WINDOW.ticks + 1));
        assert!(p.realtime().is_none(), "too far apart");
        p.put(&request(0, 12));
        let (k, reqs) = p.realtime().unwrap();
        assert_eq!(k, 13);
        assert!(
            reqs[..2].iter().all(|r| r.header.tick == 13),
            "stamped with 13"
        );
        assert_eq!((reqs[0].robot, reqs[1].robot), (0, 1));
        assert!(p.realtime().is_none(), "13 answered");
        // The left arm's next request does not make a newer tick: still 13.
        p.put(&request(0, 13));
        assert!(p.realtime().is_none());
        p.put(&request(1, 14));
        assert_eq!(p.realtime().map(|(k, _)| k), Some(14));
        // An old request does not replace a newer one.
        p.put(&request(1, 11));
        p.put(&request(0, 15));
        assert_eq!(p.realtime().map(|(k, _)| k), Some(15));
    }

    fn mission() -> Mission {
        let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/cooperative.toml");
        Mission::load(config, &[]).unwrap()
    }

    /// A status of `controller` at `tick` with all its tasks reached and active (or not).
    fn status(mission: &Mission, controller: u32, tick: u64, reached: bool) -> ControllerStatus {
        let mut s = ControllerStatus {
            controller,
            ..ControllerStatus::default()
        };
        s.header.tick = tick;
        let tasks = &mission.controllers()[controller as usize].tasks;
        for (k, &t) in tasks.iter().enumerate() {
            s.tasks[k] = TaskStatus {
                task: t as u32,
                reached: u8::from(reached),
                activation: if reached { 1.0 } else { 0.0 },
                ..TaskStatus::default()
            };
        }
        s.task_count = tasks.len() as u32;
        s
    }

    #[test]
    fn every_controllers_status_of_a_tick_decides_the_next_phase_oldest_first() {
        let m = mission();
        let mut keeper = PhaseKeeper::new(&m, 2, None);
        assert_eq!(keeper.phase(), Sequencer::new(&m).phase());
        keeper.put(&status(&m, 0, 3, false));
        keeper.put(&status(&m, 0, 4, false));
        keeper.put(&status(&m, 1, 4, false));
        assert_eq!(keeper.next_phase().map(|p| p.header.tick), Some(5));
        assert!(
            keeper.next_phase().is_none(),
            "tick 3 waits for controller 1"
        );
        keeper.put(&status(&m, 1, 3, false));
        assert!(
            keeper.next_phase().is_none(),
            "3 is older than the sequenced 4"
        );
        keeper.put(&status(&m, 1, 6, false));
        keeper.put(&status(&m, 1, 5, false));
        keeper.put(&status(&m, 0, 6, false));
        keeper.put(&status(&m, 0, 5, false));
        let ticks: Vec<u64> = std::iter::from_fn(|| keeper.next_phase())
            .map(|p| p.header.tick)
            .collect();
        assert_eq!(ticks, [6, 7]);
    }

    #[test]
    fn the_phase_follows_the_sequencer_on_the_folded_outcomes() {
        let m = mission();
        let mut keeper = PhaseKeeper::new(&m, 2, None);
        let mut seq = Sequencer::new(&m);
        let mut outcomes = vec![Outcome::default(); m.tasks.len()];
        // Long enough for any action's minimum time, reached from tick 200 on.
        for k in 0..400 {
            let reached = k >= 200;
            let statuses = [status(&m, 0, k, reached), status(&m, 1, k, reached)];
            for s in &statuses {
                keeper.put(s);
            }
            fold_outcomes(&mut outcomes, &statuses);
            seq.observe(k, &outcomes);
            let mut want = *seq.phase();
            want.header.tick = k + 1;
            assert_eq!(keeper.next_phase(), Some(want), "tick {k}");
        }
        assert!(
            keeper.phase().action > 0,
            "the statuses moved the mission on"
        );
    }

    #[test]
    fn a_restarted_keeper_resumes_from_the_plants_phase() {
        let m = mission();
        let mut state = PlantState::default();
        state.header.tick = 1234;
        state.phase.action = 2;
        state.phase.switch_tick = 1000;
        state.phase.grasped = 1;
        let mut keeper = PhaseKeeper::new(&m, 2, Some(&state));
        let p = keeper.phase();
        assert_eq!(
            (p.action, p.switch_tick, p.grasped, p.header.tick),
            (2, 1000, 1, 1234)
        );
        keeper.put(&status(&m, 0, 1234, false));
        keeper.put(&status(&m, 1, 1234, false));
        let next = keeper.next_phase().unwrap();
        assert_eq!((next.action, next.header.tick), (2, 1235));
    }
}
