//! The recording indexed for the drivers: each input by what names it (tick, robot,
//! controller), each sender's outputs by life (epoch), in send order (seq).

use std::collections::{BTreeMap, HashMap};

use tandem_messages::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, MissionPhase, Payload, PlantState,
};
use tandem_missions::Mission;
use tandem_recording::topics::Names;
use tandem_runtime::{Mode, Msg};

use crate::recorded::{At, Recorded};

/// The recording, indexed; outputs with a tick at or after `cut` are left out.
pub struct Index<'a> {
    /// The run's timing mode.
    pub mode: Mode,
    /// The first tick not compared.
    pub cut: u64,
    /// Whether the replayed outputs are kept (`--record`) or only compared.
    pub keep: bool,
    names: Names,
    states: HashMap<u64, &'a PlantState>,
    phases: HashMap<u64, &'a MissionPhase>,
    phase_messages: HashMap<(u64, u64), &'a MissionPhase>,
    requests: HashMap<(u32, u64), &'a CoopRequest>,
    statuses: HashMap<(u32, u64), &'a ControllerStatus>,
    /// Every recorded command, by robot and tick.
    pub commands: HashMap<(u32, u64), Vec<&'a Command>>,
    /// Every recorded velocity, by tick.
    pub velocities: HashMap<u64, Vec<&'a CoopVelocity>>,
    rec: &'a Recorded,
}

/// The newest (highest epoch; the later recorded on a tie) message for each key.
fn newest<T: Payload, K: std::hash::Hash + Eq>(
    v: &[At<T>],
    key: impl Fn(&T) -> K,
) -> HashMap<K, &T> {
    let mut out: HashMap<K, &T> = HashMap::new();
    for m in v {
        let k = key(&m.msg);
        if out
            .get(&k)
            .is_none_or(|old| old.header().epoch <= m.msg.header().epoch)
        {
            out.insert(k, &m.msg);
        }
    }
    out
}

/// Messages grouped by epoch (oldest life first), each life in seq order.
pub fn lives<'a, T: Payload>(v: impl Iterator<Item = &'a T>) -> BTreeMap<u64, Vec<&'a T>> {
    let mut out: BTreeMap<u64, Vec<&'a T>> = BTreeMap::new();
    for m in v {
        out.entry(m.header().epoch).or_default().push(m);
    }
    for l in out.values_mut() {
        l.sort_by_key(|m| m.header().seq);
    }
    out
}

impl<'a> Index<'a> {
    /// `rec` indexed for `mission`, compared before tick `cut`.
    pub fn new(rec: &'a Recorded, mission: &'a Mission, cut: u64) -> Self {
        let mut commands: HashMap<(u32, u64), Vec<&Command>> = HashMap::new();
        for c in &rec.commands {
            commands
                .entry((c.msg.robot, c.msg.header.tick))
                .or_default()
                .push(&c.msg);
        }
        let mut velocities: HashMap<u64, Vec<&CoopVelocity>> = HashMap::new();
        for v in &rec.velocities {
            velocities
                .entry(v.msg.header.tick)
                .or_default()
                .push(&v.msg);
        }
        Self {
            mode: rec.mode(),
            cut,
            keep: false,
            names: Names::of(mission),
            states: newest(&rec.states, |s| s.header.tick),
            phases: newest(&rec.phases, |p| p.header.tick),
            phase_messages: rec
                .phases
                .iter()
                .map(|p| ((p.msg.header.epoch, p.msg.header.seq), &p.msg))
                .collect(),
            requests: newest(&rec.requests, |r| (r.robot, r.header.tick)),
            statuses: newest(&rec.statuses, |s| (s.controller, s.header.tick)),
            commands,
            velocities,
            rec,
        }
    }

    /// The plant state of tick `k` (of the newest plant life that has it).
    pub fn state(&self, k: u64) -> Option<&'a PlantState> {
        self.states.get(&k).copied()
    }

    /// The phase owner's phase stamped `k`.
    pub fn phase(&self, k: u64) -> Option<&'a MissionPhase> {
        self.phases.get(&k).copied()
    }

    /// The phase message sent with `header`'s epoch and seq (the very one a plant state
    /// carries as the phase it followed).
    pub fn phase_message(&self, header: &tandem_messages::Header) -> Option<&'a MissionPhase> {
        self.phase_messages
            .get(&(header.epoch, header.seq))
            .copied()
            .filter(|p| p.header.tick == header.tick)
    }

    /// Robot `robot`'s request of tick `k`.
    pub fn request(&self, robot: u32, k: u64) -> Option<&'a CoopRequest> {
        self.requests.get(&(robot, k)).copied()
    }

    /// Controller `controller`'s status of tick `k`.
    pub fn status(&self, controller: u32, k: u64) -> Option<&'a ControllerStatus> {
        self.statuses.get(&(controller, k)).copied()
    }

    /// The recording itself.
    pub fn recorded(&self) -> &'a Recorded {
        self.rec
    }

    /// The recording topic of an output (None: not a compared payload).
    pub fn topic_of(&self, m: &Msg<'_>) -> Option<String> {
        if !crate::senders::replays(m.topic()) {
            return None;
        }
        self.names.channel(*m).map(str::to_string)
    }
}
