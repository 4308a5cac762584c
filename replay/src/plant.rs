//! The plant's lives replayed. Its state is a complete checkpoint of the world, so each
//! step is the plant node restored from its own previous (replayed) state, as a
//! restarted plant is, then fed the phase and the commands its next state names
//! (`phase.header.tick`, `command_tick` per robot, `held` telling a hold from a command).

use tandem_messages::{Command, MissionPhase, PlantState, NO_COMMAND};
use tandem_missions::Mission;
use tandem_plant::{PlantNode, PlantOptions};
use tandem_runtime::{MemoryIo, Mode, Msg, Owned, Process, Woken};

use crate::index::{lives, Index};
use crate::life::Life;
use crate::NodeError;

/// The command robot `r` moved on in the step that produced `next` (None: held without
/// one), from the recorded ones of its tick: the one whose hold flag the state reports, of
/// the newest controller life.
fn applied<'a>(ix: &'a Index<'_>, next: &PlantState, r: usize) -> Option<&'a Command> {
    let t = next.command_tick[r];
    if t == NO_COMMAND {
        return None;
    }
    let all = ix.commands.get(&(r as u32, t))?;
    let held = u32::from(next.robots[r].held);
    let newest = |v: Vec<&'a Command>| v.into_iter().max_by_key(|c| c.header.epoch);
    newest(all.iter().copied().filter(|c| c.hold == held).collect()).or_else(|| newest(all.clone()))
}

/// The phase the plant followed in that step: the owner's message its state names by
/// its header (tick, epoch, seq), or the state's own copy of it if that message is not in
/// the recording.
fn followed(ix: &Index<'_>, next: &PlantState) -> MissionPhase {
    ix.phase_message(&next.phase.header)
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

/// Every life of the plant.
pub fn replay<'a>(ix: &Index<'a>, mission: &Mission) -> Result<Vec<Life<'a>>, NodeError> {
    let rec = ix.recorded();
    let all = lives(rec.states.iter().map(|s| &s.msg));
    let stepper = Stepper::new(mission);
    let robots = mission.robots.len();
    let mut out = Vec::new();
    let mut previous: Vec<&PlantState> = Vec::new();
    for (&epoch, states) in &all {
        let states: Vec<&PlantState> = states
            .iter()
            .filter(|s| s.header.tick < ix.cut)
            .copied()
            .collect();
        let Some(first) = states.first() else {
            continue;
        };
        // The first life starts from the mission; a restart from the checkpoint, the
        // dead plant's state of that tick (its own first state if that is not recorded).
        let from = if out.is_empty() && first.header.tick == 0 {
            None
        } else {
            let dead = previous
                .iter()
                .rev()
                .find(|s| s.header.tick == first.header.tick);
            Some(**dead.unwrap_or(first))
        };
        let topic = || tandem_recording::topics::STATE.to_string();
        let recorded = states.iter().map(|s| (topic(), Msg::State(s)));
        let mut life = Life::new(recorded, ix.keep);
        let (_, io) = stepper.start(from.as_ref(), epoch)?;
        let mut last = io.sent.iter().find_map(|m| match m {
            Owned::State(s) => Some(*s),
            _ => None,
        });
        let mut seq = 0;
        if let Some(s) = last {
            life.push(topic(), Owned::State(s));
            seq += 1;
        }
        for next in &states[1..] {
            let commands: Vec<Option<&Command>> =
                (0..robots).map(|r| applied(ix, next, r)).collect();
            let from = last.unwrap_or(**first);
            let mut s = stepper.step(&from, &followed(ix, next), &commands, epoch)?;
            s.header.seq = seq;
            seq += 1;
            life.push(topic(), Owned::State(s));
            last = Some(s);
        }
        out.push(life);
        previous = states;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recorded::Recorded;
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
        let m = mission("cooperative");
        let mut rec = Recorded::default();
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
            let data = serde_json::to_vec(&c).unwrap();
            rec.message(0, "/command/left", &data).unwrap();
        }
        let ix = Index::new(&rec, &m, u64::MAX);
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
