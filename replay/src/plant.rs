//! The plant's lives replayed. Its state is a complete checkpoint of the world, so each
//! step is the plant node restored from its own previous (replayed) state, as a
//! restarted plant is, then fed the phase and the commands its next state names
//! (`phase.header.tick`, `command_tick` per robot, `held` telling a hold from a command).

use std::collections::BTreeMap;

use tandem_messages::{Command, MissionPhase, PlantState, NO_COMMAND};
use tandem_missions::Mission;
use tandem_plant::{PlantNode, PlantOptions};
use tandem_runtime::{MemoryIo, Mode, Msg, Owned, Process, Woken};

use crate::life::Life;
use crate::window::Window;
use crate::{Feed, NodeError};

/// The command robot `r` moved on in the step that produced `next` (None: held without
/// one), from the recorded ones of its tick: the one whose hold flag the state reports, of
/// the newest controller life.
fn applied<'w>(w: &'w Window, next: &PlantState, r: usize) -> Option<&'w Command> {
    let t = next.command_tick[r];
    if t == NO_COMMAND {
        return None;
    }
    let held = u32::from(next.robots[r].held);
    let newest = |v: &mut dyn Iterator<Item = &'w Command>| v.max_by_key(|c| c.header.epoch);
    newest(&mut w.commands(r as u32, t).filter(|c| c.hold == held))
        .or_else(|| newest(&mut w.commands(r as u32, t)))
}

/// The phase the plant followed in that step: the owner's message its state names by
/// its header (tick, epoch, seq), or the state's own copy of it if that message is not in
/// the recording.
fn followed(w: &Window, next: &PlantState) -> MissionPhase {
    w.phase_message(&next.phase.header)
        .copied()
        .unwrap_or(next.phase)
}

/// One plant node of one step (or a life's start): a mission whose time limit is that
/// step, so that its buffers are a step's.
struct Stepper {
    mission: Mission,
    options: PlantOptions,
    period_ns: u64,
}

impl Stepper {
    fn new(mission: &Mission) -> Self {
        let mut m = mission.clone();
        m.max_time_s = m.dt;
        Self {
            period_ns: (1e9 / mission.rate_hz).round() as u64,
            mission: m,
            options: PlantOptions {
                mode: Mode::Realtime,
                resume: true,
                paced_by_logger: false,
                timed: false,
            },
        }
    }

    /// The state a plant node started from `from` publishes (None: the mission's initial
    /// state).
    fn start(
        &self,
        from: Option<&PlantState>,
        epoch: u64,
    ) -> Result<(PlantNode, MemoryIo), NodeError> {
        let mut io = MemoryIo::at(1_000_000);
        io.epoch = epoch;
        let options = PlantOptions {
            resume: from.is_some(),
            ..self.options
        };
        if let Some(s) = from {
            io.offer(tandem_bus::RESTORE, *s);
        }
        let mut node = PlantNode::new(&self.mission, options)?.quiet();
        node.start(&mut io)?;
        Ok((node, io))
    }

    /// The state after one step from `from`, on `phase` and `commands`.
    fn step(
        &self,
        from: &PlantState,
        phase: &MissionPhase,
        commands: &[Option<&Command>],
        epoch: u64,
    ) -> Result<PlantState, NodeError> {
        let (mut node, mut io) = self.start(Some(from), epoch)?;
        io.sent.clear();
        node.input(Msg::Phase(phase), &mut io)?;
        for c in commands.iter().flatten() {
            node.input(Msg::Command(c), &mut io)?;
        }
        io.now_ns += self.period_ns;
        node.wake(Woken::event_at(io.now_ns), &mut io)?;
        io.sent
            .iter()
            .find_map(|m| match m {
                Owned::State(s) => Some(*s),
                _ => None,
            })
            .ok_or(NodeError::NoStateAfter(from.header.tick))
    }
}

/// One plant life: its comparison and its last replayed state.
struct PlantLife {
    life: Life,
    /// Its first recorded state, and its last replayed one.
    first: Option<PlantState>,
    last: Option<PlantState>,
    seq: u64,
    started: bool,
}

/// The plant's lives, fed tick by tick.
pub struct Plant {
    stepper: Stepper,
    robots: usize,
    lives: BTreeMap<u64, PlantLife>,
}

const TOPIC: &str = tandem_recording::topics::STATE;

impl Plant {
    /// The plant of `mission`'s run, before any tick.
    pub fn new(mission: &Mission) -> Self {
        Self {
            stepper: Stepper::new(mission),
            robots: mission.robots.len(),
            lives: BTreeMap::new(),
        }
    }

    /// Tick `k`'s recorded states (before the cut), each into its life (`keep`: the life
    /// keeps what it replays).
    pub fn record(&mut self, f: &Feed<'_>, k: u64) {
        let (w, keep) = (f.w, f.keep);
        let tick = w.tick(k).filter(|_| k < f.cut);
        for s in tick.into_iter().flat_map(|t| t.states()) {
            let l = self
                .lives
                .entry(s.header.epoch)
                .or_insert_with(|| PlantLife {
                    life: Life::new(keep),
                    first: None,
                    last: None,
                    seq: 0,
                    started: false,
                });
            l.life.record(TOPIC, Msg::State(s));
        }
    }

    /// Replays tick `k`: each life with a state of it starts there (its first) or steps
    /// to it. The first life starts from the mission; a restart from the checkpoint, the
    /// dead plant's state of that tick (its own first state if that is not recorded).
    pub fn replay(&mut self, f: &Feed<'_>, k: u64) -> Result<(), NodeError> {
        let w = f.w;
        let Some(tick) = w.tick(k).filter(|_| k < f.cut) else {
            return Ok(());
        };
        for next in tick.states() {
            let epoch = next.header.epoch;
            let previous = self.lives.range(..epoch).next_back().map(|(&e, _)| e);
            let Some(l) = self.lives.get_mut(&epoch) else {
                continue;
            };
            if !l.started {
                l.started = true;
                let from = if previous.is_none() && k == 0 {
                    None
                } else {
                    let dead = tick.states().filter(|s| Some(s.header.epoch) == previous);
                    Some(*dead.last().unwrap_or(next))
                };
                let (_, io) = self.stepper.start(from.as_ref(), epoch)?;
                l.last = io.sent.iter().find_map(|m| match m {
                    Owned::State(s) => Some(*s),
                    _ => None,
                });
                if let Some(s) = l.last {
                    l.life.push(TOPIC.to_string(), Msg::State(&s));
                    l.seq += 1;
                }
                l.first = Some(*next);
                continue;
            }
            let commands: [Option<&Command>; tandem_messages::MAX_ROBOTS] =
                std::array::from_fn(|r| (r < self.robots).then(|| applied(w, next, r)).flatten());
            let from = l.last.or(l.first).unwrap_or(*next);
            let mut s =
                self.stepper
                    .step(&from, &followed(w, next), &commands[..self.robots], epoch)?;
            s.header.seq = l.seq;
            l.seq += 1;
            l.life.push(TOPIC.to_string(), Msg::State(&s));
            l.last = Some(s);
        }
        Ok(())
    }

    /// Takes the kept outputs of every life before tick `before`.
    pub fn take(&mut self, before: u64, out: &mut Vec<crate::recorded::Parsed>) {
        for l in self.lives.values_mut() {
            l.life.take(before, out);
        }
    }

    /// Every life, oldest first.
    pub fn finish(self) -> Vec<Life> {
        self.lives.into_values().map(|l| l.life).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recorded::Parsed;
    use tandem_testkit::{mission, WithHeader};

    /// Robot 0's command of `tick` in `epoch`, a hold or not.
    fn command(tick: u64, epoch: u64, hold: u32, v: f64) -> Command {
        Command {
            hold,
            ..tandem_testkit::command(0, tick, v).with_epoch(epoch)
        }
    }

    #[test]
    fn the_applied_command_is_the_one_of_the_stamped_tick_and_hold_flag() {
        let mut w = Window::default();
        // Tick 5: the command, then (the plant went silent) the zero one, both epoch 1;
        // a restarted controller's command of tick 5 in epoch 2.
        for (i, c) in [
            command(5, 1, 0, 0.5),
            command(5, 1, 1, 0.0),
            command(5, 2, 0, 0.7),
        ]
        .iter()
        .enumerate()
        {
            let mut c = *c;
            c.header.seq = i as u64;
            assert!(w.insert(0, Parsed::Command(c)));
        }
        let ix = w;
        let mut next = PlantState::default();
        next.command_tick[0] = 5;
        assert_eq!(
            applied(&ix, &next, 0).unwrap().qdot[0],
            0.7,
            "the newest life's"
        );
        next.robots[0].held = 1;
        assert_eq!(
            applied(&ix, &next, 0).unwrap().hold,
            1,
            "the state says held"
        );
        next.command_tick[0] = NO_COMMAND;
        assert!(applied(&ix, &next, 0).is_none());
        next.command_tick[0] = 6;
        assert!(applied(&ix, &next, 0).is_none(), "not recorded");
    }

    #[test]
    fn a_step_from_a_state_on_its_commands_is_the_plants_own_step() {
        let m = mission("cooperative");
        let stepper = Stepper::new(&m);
        let (_, io) = stepper.start(None, 1).unwrap();
        let Some(Owned::State(s0)) = io.sent.first().copied() else {
            panic!("the initial state")
        };
        let phase = MissionPhase::default();
        let c = command(0, 1, 0, 0.1);
        let mut right = c;
        right.robot = 1;
        let s1 = stepper
            .step(&s0, &phase, &[Some(&c), Some(&right)], 1)
            .unwrap();
        let mut plant = tandem_plant::Plant::new(&m);
        plant.follow(&phase);
        plant.step(&[Some(c), Some(right)]);
        let want = plant.state();
        assert_eq!(s1.header.tick, 1);
        assert_eq!(s1.robots, want.robots);
        assert_eq!(s1.command_tick, want.command_tick);
        assert_eq!(s1.object, want.object);
    }
}
