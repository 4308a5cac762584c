//! The coordinator process's decisions, each a small pure type: which requests pair into
//! one answer, and which ticks have every controller's status (the next phase).
//!
//! Messages are kept by tick in small rings: no allocation per tick.

use tandem_messages::protocol::newest_common_tick;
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
/// Only requests of one tick pair. Lockstep: every complete tick, oldest first. Real time:
/// the newest complete tick newer than the last answered (an older one is past use).
/// Never twice for one tick, never an older tick after a newer one.
#[derive(Clone, Debug)]
pub struct RequestPairing {
    arms: usize,
    ring: [Slot<CoopRequest>; RING],
    newest: Option<u64>,
    answered: Option<u64>,
}

impl RequestPairing {
    /// The pairing of `arms` arms (robots `0..arms`).
    pub fn new(arms: usize) -> Self {
        Self {
            arms: arms.min(MAX_ROBOTS),
            ring: [Slot::default(); RING],
            newest: None,
            answered: None,
        }
    }

    /// Takes in a request (one of an unknown robot is dropped).
    pub fn put(&mut self, r: &CoopRequest) {
        let robot = r.robot as usize;
        if robot >= self.arms {
            return;
        }
        let k = r.header.tick;
        let slot = &mut self.ring[(k % RING as u64) as usize];
        // A request older than the ring holds would evict a newer tick.
        if slot.tick != u64::MAX && slot.tick > k {
            return;
        }
        slot.put(k, robot, *r);
        self.newest = Some(self.newest.map_or(k, |n| n.max(k)));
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

    /// Real time: the newest tick newer than the last answered with every arm's request of
    /// it (then counted as answered), and those requests.
    pub fn realtime(&mut self) -> Option<(u64, &[CoopRequest])> {
        let newest = self.newest?;
        let oldest = self
            .answered
            .map_or(0, |a| a + 1)
            .max((newest + 1).saturating_sub(RING as u64));
        let (ring, arms) = (&self.ring, self.arms);
        let complete = |t: u64| {
            let s = &ring[(t % RING as u64) as usize];
            s.tick == t && s.count == arms
        };
        let k = newest_common_tick(oldest, newest, complete)?;
        self.answered = Some(k);
        Some((k, &self.ring[(k % RING as u64) as usize].items[..self.arms]))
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
    use tandem_testkit::{mission, request};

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
    fn real_time_answers_only_requests_of_one_tick_the_newest_first() {
        let mut p = RequestPairing::new(2);
        let answer =
            |p: &mut RequestPairing| p.realtime().map(|(k, r)| (k, r[0].robot, r[1].robot));
        p.put(&request(0, 10));
        assert!(p.realtime().is_none(), "one arm only");
        p.put(&request(1, 11));
        assert!(p.realtime().is_none(), "a tick apart: never paired");
        p.put(&request(0, 11));
        assert_eq!(answer(&mut p), Some((11, 0, 1)));
        assert!(p.realtime().is_none(), "11 answered");
        // The left arm's late request of 10 completes an older tick: past use.
        p.put(&request(1, 10));
        assert!(p.realtime().is_none());
        // Two complete ticks at once: the newest; the older one is never answered after.
        for k in [12, 13] {
            p.put(&request(0, k));
            p.put(&request(1, k));
        }
        assert_eq!(answer(&mut p), Some((13, 0, 1)));
        assert!(p.realtime().is_none());
    }

    #[test]
    fn real_time_a_missing_arm_is_never_answered_and_a_late_request_evicts_nothing() {
        let mut p = RequestPairing::new(2);
        for k in 20..30 {
            p.put(&request(0, k));
        }
        assert!(p.realtime().is_none(), "the right arm is missing");
        p.put(&request(1, 20)); // older than the ring holds: dropped
        assert!(p.realtime().is_none());
        p.put(&request(1, 29));
        assert_eq!(p.realtime().map(|(k, _)| k), Some(29));
    }

    /// A status of `controller` at `tick` with all its tasks reached and active (or not).
    fn status(mission: &Mission, controller: u32, tick: u64, reached: bool) -> ControllerStatus {
        let mut s = tandem_testkit::status(controller, tick);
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
        let m = mission("cooperative");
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
        let m = mission("cooperative");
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
        let m = mission("cooperative");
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
