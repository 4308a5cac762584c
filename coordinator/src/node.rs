//! The coordinator as a [`Process`]: answers the arms' cooperation requests with feasible
//! object velocities, and owns the mission phase (from the controllers' statuses).

use std::time::Duration;

use tandem_bus::TopicId;
use tandem_messages::Role;
use tandem_missions::Mission;
use tandem_runtime::{Io, IoError, Mode, Msg, Next, Priority, Process, Spec, Woken};

use crate::collect::{PhaseKeeper, RequestPairing};
use crate::Coordinator;

/// How long the coordinator waits idle; its publishers are refreshed at least this often.
const REFRESH_EVERY: Duration = Duration::from_millis(50);
/// Start: how long to look for the plant's state of a run in progress.
const RESTART_PATIENCE: Duration = Duration::from_millis(100);

/// A coordinator failure.
#[derive(Debug, thiserror::Error)]
pub enum CoordinatorError {
    /// A port failed.
    #[error(transparent)]
    Io(#[from] IoError),
}

/// The coordinator process of a per-robot mission.
pub struct CoordinatorNode {
    mission: Mission,
    coordinator: Coordinator,
    realtime: bool,
    pairing: RequestPairing,
    /// From the start of the mission; a restart resumes the plant's phase.
    keeper: PhaseKeeper,
    controllers: usize,
    last_refresh_ns: u64,
}

impl CoordinatorNode {
    /// The coordinator of `mission`.
    pub fn new(mission: &Mission, mode: Mode) -> Self {
        let arms = mission.robots.len();
        let controllers = mission.controllers().len();
        Self {
            coordinator: Coordinator::for_mission(mission),
            realtime: mode == Mode::Realtime,
            pairing: RequestPairing::new(arms),
            keeper: PhaseKeeper::new(mission, controllers, None),
            controllers,
            last_refresh_ns: 0,
            mission: mission.clone(),
        }
    }

    /// The phase keeper.
    pub fn keeper(&self) -> &PhaseKeeper {
        &self.keeper
    }

    /// The answers due: every tick every arm's request is in for (lockstep), or the newest
    /// such tick (real time).
    fn answer(&mut self, io: &mut dyn Io) -> Result<(), CoordinatorError> {
        if self.realtime {
            let paired_ns = io.now_ns();
            if let Some((k, reqs)) = self.pairing.realtime() {
                let mut answer = self.coordinator.step(k, reqs);
                answer.paired_ns = paired_ns;
                io.send(Msg::Velocity(&answer))?;
            }
        } else {
            while let Some((k, reqs)) = self.pairing.lockstep() {
                io.send(Msg::Velocity(&self.coordinator.step(k, reqs)))?;
            }
        }
        Ok(())
    }
}

impl Process for CoordinatorNode {
    type Error = CoordinatorError;

    fn spec(&self) -> Spec {
        use TopicId::*;
        Spec {
            role: Role::Coordinator,
            // The state at start only (a restart resumes the plant's phase), then closed.
            inputs: vec![Request, Status, State],
            outputs: vec![Velocity, Phase],
            priority: Priority::Fifo(70),
        }
    }

    fn start(&mut self, io: &mut dyn Io) -> Result<Next, CoordinatorError> {
        // A run in progress (this is a restart): resume from the phase the plant follows.
        let running = io
            .newest_of(tandem_bus::PLANT_STATE, RESTART_PATIENCE)?
            .filter(|s| s.header.tick > 0);
        io.close_input(TopicId::State)?;
        if let Some(s) = &running {
            self.keeper = PhaseKeeper::new(&self.mission, self.controllers, Some(s));
        }
        io.send(Msg::Phase(self.keeper.phase()))?;
        self.last_refresh_ns = io.now_ns();
        Ok(Next::Wait(REFRESH_EVERY))
    }

    fn input(&mut self, msg: Msg<'_>, _io: &mut dyn Io) -> Result<(), CoordinatorError> {
        match msg {
            Msg::Request(r) => self.pairing.put(r),
            Msg::Status(s) => self.keeper.put(s),
            _ => {}
        }
        Ok(())
    }

    fn wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, CoordinatorError> {
        // Idle, or every 50 ms anyway: late and restarted subscribers get the last phase.
        if !woken.by_event
            || woken.at_ns.saturating_sub(self.last_refresh_ns) > REFRESH_EVERY.as_nanos() as u64
        {
            io.refresh(TopicId::Phase)?;
            io.refresh(TopicId::Velocity)?;
            self.last_refresh_ns = woken.at_ns;
        }
        self.answer(io)?;
        // Ticks with every controller's status, oldest first: the next phase.
        while let Some(next) = self.keeper.next_phase() {
            io.send(Msg::Phase(&next))?;
        }
        Ok(Next::Wait(REFRESH_EVERY))
    }

    fn stop(&mut self, _io: &mut dyn Io) -> Result<(), CoordinatorError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::PlantState;
    use tandem_runtime::{MemoryIo, Owned};
    use tandem_testkit::{mission, request, status};

    fn started(mode: Mode, io: &mut MemoryIo) -> CoordinatorNode {
        let mut node = CoordinatorNode::new(&mission("cooperative"), mode);
        node.start(io).unwrap();
        io.take();
        node
    }

    fn woken(at_ns: u64) -> Woken {
        Woken::event_at(at_ns)
    }

    /// The ticks of the answers sent (all valid), and of the phases.
    fn answers(io: &mut MemoryIo) -> (Vec<u64>, Vec<u64>) {
        let (mut v, mut p) = (Vec::new(), Vec::new());
        for m in io.take() {
            match m {
                Owned::Velocity(a) => {
                    assert_eq!(a.valid, 1);
                    v.push(a.header.tick);
                }
                Owned::Phase(ph) => p.push(ph.header.tick),
                other => panic!("{other:?}"),
            }
        }
        (v, p)
    }

    #[test]
    fn the_spec_reads_the_state_only_to_start() {
        let node = CoordinatorNode::new(&mission("cooperative"), Mode::Realtime);
        let spec = node.spec();
        use TopicId::*;
        assert_eq!(spec.role, Role::Coordinator);
        assert_eq!(spec.inputs, [Request, Status, State]);
        assert_eq!(spec.outputs, [Velocity, Phase]);
        assert_eq!(spec.priority, Priority::Fifo(70));
    }

    #[test]
    fn lockstep_answers_a_tick_when_both_arms_requests_of_it_are_in() {
        let mut io = MemoryIo::at(0);
        let mut node = started(Mode::Lockstep, &mut io);
        node.input(Msg::Request(&request(0, 4)), &mut io).unwrap();
        node.input(Msg::Request(&request(1, 5)), &mut io).unwrap();
        node.wake(woken(1), &mut io).unwrap();
        assert_eq!(answers(&mut io), (vec![], vec![]));
        node.input(Msg::Request(&request(1, 4)), &mut io).unwrap();
        node.wake(woken(2), &mut io).unwrap();
        assert_eq!(answers(&mut io), (vec![4], vec![]));
        node.input(Msg::Request(&request(0, 4)), &mut io).unwrap();
        node.input(Msg::Request(&request(0, 5)), &mut io).unwrap();
        node.wake(woken(3), &mut io).unwrap();
        assert_eq!(answers(&mut io), (vec![5], vec![]), "4 never twice");
    }

    #[test]
    fn real_time_answers_the_newest_tick_with_both_requests_stamped_when_paired() {
        let mut io = MemoryIo::at(0);
        let mut node = started(Mode::Realtime, &mut io);
        node.input(Msg::Request(&request(0, 10)), &mut io).unwrap();
        node.input(Msg::Request(&request(1, 11)), &mut io).unwrap();
        node.wake(woken(1), &mut io).unwrap();
        assert_eq!(answers(&mut io), (vec![], vec![]), "10 and 11 never pair");
        node.input(Msg::Request(&request(0, 11)), &mut io).unwrap();
        io.now_ns = 7_000;
        node.wake(woken(2), &mut io).unwrap();
        let paired: Vec<u64> = io
            .sent
            .iter()
            .filter_map(|m| match m {
                Owned::Velocity(v) => Some(v.paired_ns),
                _ => None,
            })
            .collect();
        assert_eq!(paired, [7_000]);
        assert_eq!(answers(&mut io), (vec![11], vec![]));
        node.input(Msg::Request(&request(1, 10)), &mut io).unwrap();
        node.wake(woken(3), &mut io).unwrap();
        assert_eq!(answers(&mut io), (vec![], vec![]), "10 is past use");
    }

    #[test]
    fn every_controllers_status_of_a_tick_sends_the_phase_of_the_next() {
        let mut io = MemoryIo::at(0);
        let mut node = started(Mode::Lockstep, &mut io);
        node.input(Msg::Status(&status(1, 8)), &mut io).unwrap();
        node.input(Msg::Status(&status(0, 9)), &mut io).unwrap();
        node.wake(woken(1), &mut io).unwrap();
        assert_eq!(answers(&mut io), (vec![], vec![]));
        node.input(Msg::Status(&status(0, 8)), &mut io).unwrap();
        node.input(Msg::Status(&status(1, 9)), &mut io).unwrap();
        node.wake(woken(2), &mut io).unwrap();
        assert_eq!(answers(&mut io), (vec![], vec![9, 10]), "oldest first");
    }

    #[test]
    fn idle_or_every_50_ms_it_refreshes_the_phase_and_the_answers() {
        let mut io = MemoryIo::at(0);
        let mut node = started(Mode::Realtime, &mut io);
        let ms = 1_000_000;
        node.wake(woken(10 * ms), &mut io).unwrap();
        assert!(io.refreshed.is_empty());
        let next = node
            .wake(
                Woken {
                    by_event: false,
                    at_ns: 20 * ms,
                    received: 0,
                },
                &mut io,
            )
            .unwrap();
        assert_eq!(next, Next::Wait(REFRESH_EVERY));
        assert_eq!(io.refreshed, [TopicId::Phase, TopicId::Velocity]);
        node.wake(woken(71 * ms), &mut io).unwrap();
        assert_eq!(io.refreshed.len(), 4, "busy, but 50 ms since");
    }

    #[test]
    fn a_restarted_coordinator_resumes_from_the_plants_phase() {
        let m = mission("cooperative");
        let mut state = PlantState::default();
        state.header.tick = 2500;
        state.phase.action = 2;
        state.phase.switch_tick = 2100;
        state.phase.grasped = 1;
        let mut io = MemoryIo::at(0);
        io.offer(tandem_bus::PLANT_STATE, state);
        let mut node = CoordinatorNode::new(&m, Mode::Lockstep);
        node.start(&mut io).unwrap();
        let sent = io.take();
        let [Owned::Phase(p)] = sent[..] else {
            panic!("{sent:?}")
        };
        assert_eq!(
            (p.action, p.switch_tick, p.grasped, p.header.tick),
            (2, 2100, 1, 2500)
        );
        node.input(Msg::Status(&status(0, 2500)), &mut io).unwrap();
        node.input(Msg::Status(&status(1, 2500)), &mut io).unwrap();
        node.wake(woken(1), &mut io).unwrap();
        let sent = io.take();
        let [Owned::Phase(next)] = sent[..] else {
            panic!("{sent:?}")
        };
        assert_eq!((next.action, next.header.tick), (2, 2501));
    }

    #[test]
    fn a_fresh_coordinator_starts_the_mission_phase() {
        let m = mission("cooperative");
        let mut io = MemoryIo::at(0);
        let mut s = PlantState::default();
        s.phase.action = 3;
        io.offer(tandem_bus::PLANT_STATE, s); // tick 0: not a run in progress
        let mut node = CoordinatorNode::new(&m, Mode::Lockstep);
        node.start(&mut io).unwrap();
        let sent = io.take();
        let [Owned::Phase(mut p)] = sent[..] else {
            panic!("{sent:?}")
        };
        p.header = Default::default();
        assert_eq!(p, *tandem_missions::phase::Sequencer::new(&m).phase());
    }
}
