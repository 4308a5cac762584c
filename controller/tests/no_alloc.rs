//! A controller's tick does not touch the heap after warm-up: `observe` and `solve`, and in
//! a cooperative action `requests` and `second_pass` too (a counting global allocator
//! watches). The cooperative mission is run in-process (plant, both arm controllers, the
//! coordinator, the sequencer) into its cooperative actions. The controller process's own
//! tick (inputs, wake-ups, sends) does not allocate either.

use tandem_controller::AnyController;
use tandem_coordinator::Coordinator;
use tandem_messages::{Command, ControllerStatus, CoopRequest};
use tandem_missions::phase::Sequencer;
use tandem_missions::{Mission, Outcome};
use tandem_plant::Plant;
use tandem_testkit::{allocations_in, mission, CountingAlloc};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn the_counter_sees_allocations() {
    let n = allocations_in(|| {
        std::hint::black_box(vec![1.0_f64; 16]);
    });
    assert!(n >= 1);
}

/// The cooperative mission stepped in-process; counts each controller's allocations.
struct Run {
    plant: Plant,
    controllers: Vec<AnyController>,
    coordinator: Coordinator,
    sequencer: Sequencer,
    outcomes: Vec<Outcome>,
    requests: Vec<CoopRequest>,
    scratch: Vec<CoopRequest>,
    commands: Vec<Option<Command>>,
    scratch_commands: Vec<Command>,
    statuses: Vec<ControllerStatus>,
}

impl Run {
    fn new(mission: &Mission) -> Self {
        let controllers: Vec<AnyController> = mission
            .controllers()
            .iter()
            .map(|spec| AnyController::new(mission, spec).unwrap())
            .collect();
        let robots = mission.robots.len();
        Self {
            plant: Plant::new(mission),
            statuses: vec![ControllerStatus::default(); controllers.len()],
            controllers,
            coordinator: Coordinator::for_mission(mission),
            sequencer: Sequencer::new(mission),
            outcomes: vec![Outcome::default(); mission.tasks.len()],
            requests: Vec::with_capacity(robots),
            scratch: Vec::with_capacity(robots),
            commands: vec![None; robots],
            scratch_commands: Vec::with_capacity(robots),
        }
    }

    /// One tick; returns whether it was cooperative and the allocations the controllers'
    /// calls made (observe, solve, requests, second_pass; commands and status).
    fn step(&mut self) -> (bool, usize) {
        let mut phase = *self.sequencer.phase();
        phase.header.tick = self.plant.state().header.tick;
        self.plant.follow(&phase);
        let state = *self.plant.state();
        let tick = state.header.tick;
        let mut allocations = 0;
        for c in &mut self.controllers {
            allocations += allocations_in(|| {
                c.observe(&state, &phase);
                c.solve();
            });
        }
        let cooperative = self.controllers.iter().any(AnyController::cooperative);
        if cooperative {
            self.requests.clear();
            for c in &self.controllers {
                let scratch = &mut self.scratch;
                allocations += allocations_in(|| c.requests(scratch));
                self.requests.extend_from_slice(&self.scratch);
            }
            let answer = self.coordinator.step(tick, &self.requests);
            for c in &mut self.controllers {
                allocations += allocations_in(|| c.second_pass(&answer));
            }
        }
        self.commands.iter_mut().for_each(|c| *c = None);
        for (k, c) in self.controllers.iter().enumerate() {
            let (scratch, status) = (&mut self.scratch_commands, &mut self.statuses[k]);
            allocations += allocations_in(|| {
                c.commands(scratch);
                *status = c.status();
            });
            for cmd in &self.scratch_commands {
                self.commands[cmd.robot as usize] = Some(*cmd);
            }
            c.for_each_outcome(|i, o| self.outcomes[i] = *o);
        }
        self.sequencer.observe(tick, &self.outcomes);
        self.plant.step(&self.commands);
        (cooperative, allocations)
    }
}

#[test]
fn a_controllers_tick_does_not_allocate_after_warm_up() {
    let mission = mission("cooperative");
    let mut run = Run::new(&mission);
    // Warm-up: the first ticks (and the grasp) may size things once.
    const WARM_UP: usize = 2;
    let mut plain = (0, 0);
    let mut cooperative = (0, 0);
    let mut since_cooperative = 0;
    let max = mission.max_ticks();
    for k in 0..max {
        if run.sequencer.completed() {
            break;
        }
        let (coop, n) = run.step();
        since_cooperative = if coop { since_cooperative + 1 } else { 0 };
        if k < WARM_UP as u64 || (coop && since_cooperative <= WARM_UP) {
            continue;
        }
        let counts = if coop { &mut cooperative } else { &mut plain };
        counts.0 += 1;
        counts.1 += n;
        assert_eq!(
            n,
            0,
            "tick {k} (cooperative: {coop}, action {}) allocated {n} times",
            run.sequencer.phase().action
        );
    }
    // The test saw both kinds of tick, many of each.
    assert!(plain.0 > 100, "{plain:?} non-cooperative ticks");
    assert!(cooperative.0 > 100, "{cooperative:?} cooperative ticks");
}

#[test]
fn the_controller_process_ticks_without_allocating() {
    use tandem_controller::ControllerNode;
    use tandem_messages::{CoopVelocity, MissionPhase};
    use tandem_runtime::{MemoryIo, Mode, Msg, Process, Woken};

    let mission = mission("cooperative");
    let action = mission.actions.iter().position(|a| a.cooperative).unwrap() as u32;
    let mut phase = MissionPhase {
        action,
        grasped: 1,
        ..MissionPhase::default()
    };
    let mut plant = Plant::new(&mission);
    plant.follow(&phase);
    let mut node = ControllerNode::new(&mission, "left", Mode::Realtime).unwrap();
    let mut io = MemoryIo::at(0);
    node.start(&mut io).unwrap();
    // Room for everything sent, so that the in-memory ports do not allocate either.
    io.sent.reserve(10_000);
    io.refreshed.reserve(100);
    let mut tick = |k: u64, io: &mut MemoryIo| {
        let mut state = *plant.state();
        state.header.tick = k;
        phase.header.tick = k;
        let mut answer = CoopVelocity {
            valid: 1,
            ..CoopVelocity::default()
        };
        answer.header.tick = k;
        let at_ns = k * 1_000_000;
        let woken = Woken {
            by_event: true,
            at_ns,
            received: 2,
        };
        io.now_ns = at_ns;
        node.input(Msg::State(&state), io).unwrap();
        node.input(Msg::Phase(&phase), io).unwrap();
        node.wake(woken, io).unwrap();
        node.input(Msg::Velocity(&answer), io).unwrap();
        node.wake(woken, io).unwrap();
    };
    for k in 1..5 {
        tick(k, &mut io);
    }
    let sent = io.sent.len();
    let n = allocations_in(|| {
        for k in 5..105 {
            tick(k, &mut io);
        }
    });
    // Requests, commands and status of every tick.
    assert_eq!(io.sent.len() - sent, 300);
    assert_eq!(
        n, 0,
        "100 ticks of the controller process allocated {n} times"
    );
}
