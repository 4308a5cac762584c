//! A recording as replay reads it: every payload message with its header (epoch and seq),
//! deduplicated across logger segments, in recording order; and where it is cut.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use serde::Serialize;
use tandem_messages::topics::{
    Msg, Topic, TopicId, COMMAND, COOP_REQUEST, COOP_VELOCITY, PHASE, PLANT_STATE, STATUS,
};
use tandem_messages::Role;
use tandem_messages::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, Header, MissionPhase, Payload, PlantState,
};
use tandem_missions::Mission;
use tandem_recording::read::{files_of, for_each_message};
use tandem_recording::topics;
use tandem_recording::MissionSource;
use tandem_runtime::{Mode, Topology};

pub use crate::senders::replays;
use crate::senders::Senders;
use crate::ReplayError;

/// One recorded message and the segment (file index) it was read from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct At<T> {
    /// The file of the run it came from (index into [`Recorded::files`]).
    pub file: usize,
    /// The message.
    pub msg: T,
}

/// Where the recording stops being complete: messages of some sender are missing from
/// `tick` on (a logger's lost tail, a gap between segments). Replay compares the ticks
/// before it only.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Cut {
    /// The first tick not every message of which is in the recording.
    pub tick: u64,
    /// Why, in words.
    pub reason: String,
    /// The segment that ends there, when the messages after it are missing from the next
    /// one (a killed logger's file: its unflushed tail died with it).
    pub segment: Option<PathBuf>,
}

/// A segment that ended early (a killed logger's file), and its last plant state's tick.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Damaged {
    /// The file.
    pub file: PathBuf,
    /// The tick of the last plant state read from it (None: it has none).
    pub last_state_tick: Option<u64>,
}

/// Every payload of a run, by topic, in recording order (duplicates dropped).
#[derive(Clone, Debug, Default)]
pub struct Recorded {
    /// The files read, in order.
    pub files: Vec<PathBuf>,
    /// The mission config the recorder stored.
    pub mission: Option<MissionSource>,
    /// Segments that ended early.
    pub damaged: Vec<Damaged>,
    /// `/plant/state`.
    pub states: Vec<At<PlantState>>,
    /// `/command/<robot>`, every robot.
    pub commands: Vec<At<Command>>,
    /// `/coop/request/<robot>`, every robot.
    pub requests: Vec<At<CoopRequest>>,
    /// `/coop/velocity`.
    pub velocities: Vec<At<CoopVelocity>>,
    /// `/mission/phase`.
    pub phases: Vec<At<MissionPhase>>,
    /// `/controller/<name>/status`, every controller.
    pub statuses: Vec<At<ControllerStatus>>,
    /// Topics seen, and each message seen as (topic index, epoch, seq).
    topics: Vec<String>,
    seen: HashSet<(usize, u64, u64)>,
}

impl Recorded {
    /// Reads a run directory (every segment) or one MCAP file, each message parsed where
    /// it lies in the decompressed chunk (no copy: allocation is most of a read's time).
    pub fn read(path: &Path) -> Result<Self, ReplayError> {
        let mut rec = Recorded::default();
        // Room for every message at once: growing vectors of 2 KiB payloads copies them
        // over and over. An upper bound (a message takes at least ~100 compressed bytes);
        // pages never written cost nothing.
        let bytes: u64 = files_of(path)?
            .iter()
            .filter_map(|f| std::fs::metadata(f).ok())
            .map(|m| m.len())
            .sum();
        let room = (bytes / 100) as usize;
        rec.states.reserve(room);
        rec.commands.reserve(room);
        rec.requests.reserve(room);
        rec.velocities.reserve(room);
        rec.phases.reserve(room);
        // The statuses (the largest JSON) are parsed on another core meanwhile, into their
        // own vector (moved in whole: not copied, not held twice), duplicates dropped there.
        let (tx, rx) = std::sync::mpsc::sync_channel::<(usize, usize, Vec<u8>)>(4096);
        let worker = std::thread::spawn(move || {
            let mut seen = HashSet::new();
            let mut out: Vec<At<ControllerStatus>> = Vec::with_capacity(room);
            for (file, topic, data) in rx {
                let msg = serde_json::from_slice::<ControllerStatus>(&data)?;
                if seen.insert((topic, msg.header.epoch, msg.header.seq)) {
                    out.push(At { file, msg });
                }
            }
            Ok::<_, serde_json::Error>(out)
        });
        let seg = for_each_message(path, |file, topic, _, data| {
            if topic_of(topic) == Some(TopicId::Status) {
                let t = rec.topic_index(topic);
                let _ = tx.send((file, t, data.to_vec()));
                Ok(())
            } else {
                rec.message(file, topic, data)
            }
        });
        drop(tx);
        let statuses = worker
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p));
        let seg = seg?;
        rec.statuses = statuses.map_err(|source| ReplayError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        rec.files = seg.files;
        rec.mission = seg.mission;
        rec.damaged = rec.damaged_segments(&seg.truncated);
        if rec.states.is_empty() {
            return Err(ReplayError::Empty(path.to_path_buf()));
        }
        Ok(rec)
    }

    fn damaged_segments(&self, truncated: &[PathBuf]) -> Vec<Damaged> {
        truncated
            .iter()
            .map(|f| {
                let i = self.files.iter().position(|g| g == f);
                Damaged {
                    file: f.clone(),
                    last_state_tick: self
                        .states
                        .iter()
                        .filter(|s| Some(s.file) == i)
                        .map(|s| s.msg.header.tick)
                        .max(),
                }
            })
            .collect()
    }

    fn topic_index(&mut self, name: &str) -> usize {
        match self.topics.iter().position(|t| t == name) {
            Some(i) => i,
            None => {
                self.topics.push(name.to_string());
                self.topics.len() - 1
            }
        }
    }

    /// Takes in one message of the recording (`file` the segment's index); a message seen
    /// already (a restarted logger's history) is dropped.
    pub fn message(&mut self, file: usize, channel: &str, data: &[u8]) -> serde_json::Result<()> {
        let Some(topic) = topic_of(channel) else {
            return Ok(());
        };
        if let Some(m) = parse(topic, data)? {
            let t = self.topic_index(channel);
            self.insert(file, t, m);
        }
        Ok(())
    }

    /// Every recorded payload with its file, in recording order by topic.
    pub fn messages(&self) -> impl Iterator<Item = At<Msg<'_>>> {
        fn msgs<T: Payload>(v: &[At<T>], topic: Topic<T>) -> impl Iterator<Item = At<Msg<'_>>> {
            v.iter().map(move |m| At {
                file: m.file,
                msg: topic.msg(&m.msg),
            })
        }
        msgs(&self.states, PLANT_STATE)
            .chain(msgs(&self.commands, COMMAND))
            .chain(msgs(&self.requests, COOP_REQUEST))
            .chain(msgs(&self.velocities, COOP_VELOCITY))
            .chain(msgs(&self.phases, PHASE))
            .chain(msgs(&self.statuses, STATUS))
    }

    fn insert(&mut self, file: usize, topic: usize, m: Parsed) {
        fn push<T: Payload>(
            seen: &mut HashSet<(usize, u64, u64)>,
            v: &mut Vec<At<T>>,
            file: usize,
            topic: usize,
            msg: T,
        ) {
            let h = msg.header();
            if seen.insert((topic, h.epoch, h.seq)) {
                v.push(At { file, msg });
            }
        }
        let seen = &mut self.seen;
        match m {
            Parsed::State(x) => push(seen, &mut self.states, file, topic, *x),
            Parsed::Phase(x) => push(seen, &mut self.phases, file, topic, x),
            Parsed::Velocity(x) => push(seen, &mut self.velocities, file, topic, *x),
            Parsed::Command(x) => push(seen, &mut self.commands, file, topic, x),
            Parsed::Request(x) => push(seen, &mut self.requests, file, topic, *x),
            Parsed::Status(x) => push(seen, &mut self.statuses, file, topic, *x),
        }
    }

    /// The timing mode of the run: the real-time plant stamps each state with its step's
    /// lateness behind the deadline (never exactly zero on a real clock), lockstep with 0.
    pub fn mode(&self) -> Mode {
        if self.states.iter().any(|s| s.msg.lateness_us != 0.0) {
            Mode::Realtime
        } else {
            Mode::Lockstep
        }
    }

    /// Where messages are missing, if anywhere (the earliest such tick).
    pub fn cut(&self, mission: &Mission) -> Option<Cut> {
        let topo = Topology::of(mission);
        let senders = Senders::of(mission);
        // Senders by index: the plant, the coordinator, the phase owner, each controller.
        let mut roles = vec![Role::Plant, Role::Coordinator, topo.phase_owner()];
        roles.extend(topo.controller_roles());
        let names: Vec<String> = roles.iter().map(ToString::to_string).collect();
        // Each sender's messages of each service (named by its last segment: `state`).
        let mut streams: BTreeMap<(&str, usize), Vec<(usize, Header)>> = BTreeMap::new();
        for At { file, msg } in self.messages() {
            let sender = senders
                .of_msg(msg)
                .and_then(|r| roles.iter().position(|x| x == r))
                .unwrap_or(usize::MAX);
            let service = msg.topic().name().rsplit('/').next().unwrap_or_default();
            streams
                .entry((service, sender))
                .or_default()
                .push((file, *msg.header()));
        }
        let last_damaged = self
            .damaged
            .iter()
            .any(|d| self.files.last() == Some(&d.file))
            .then(|| self.files.len() - 1);
        streams
            .iter()
            .filter_map(|((service, sender), v)| {
                let name = names.get(*sender).map_or("?", String::as_str);
                stream_cut(service, name, v, last_damaged)
            })
            .min_by_key(|(c, _)| c.tick)
            .map(|(mut c, file)| {
                c.segment = file.and_then(|f| self.files.get(f).cloned());
                c
            })
    }
}

/// The topic of a recorded `channel`, if replay reads it.
fn topic_of(channel: &str) -> Option<TopicId> {
    topics::parse(channel)
        .map(|(t, _)| t)
        .filter(|t| replays(*t))
}

/// One parsed payload.
enum Parsed {
    State(Box<PlantState>),
    Phase(MissionPhase),
    Velocity(Box<CoopVelocity>),
    Command(Command),
    Request(Box<CoopRequest>),
    Status(Box<ControllerStatus>),
}

/// The payload of `topic` in `data` (one [`replays`] reads).
fn parse(topic: TopicId, data: &[u8]) -> serde_json::Result<Option<Parsed>> {
    use serde_json::from_slice as json;
    Ok(Some(match topic {
        TopicId::State => Parsed::State(json(data)?),
        TopicId::Phase => Parsed::Phase(json(data)?),
        TopicId::Velocity => Parsed::Velocity(json(data)?),
        TopicId::Command => Parsed::Command(json(data)?),
        TopicId::Request => Parsed::Request(json(data)?),
        TopicId::Status => Parsed::Status(json(data)?),
        _ => return Ok(None),
    }))
}

/// The cut of one sender's messages of one service: a seq missing within an epoch (or at
/// its start), or, when the last segment is damaged, the end of the newest epoch in it.
fn stream_cut(
    service: &str,
    sender: &str,
    msgs: &[(usize, Header)],
    last_damaged: Option<usize>,
) -> Option<(Cut, Option<usize>)> {
    let mut epochs: BTreeMap<u64, Vec<(usize, Header)>> = BTreeMap::new();
    for m in msgs {
        epochs.entry(m.1.epoch).or_default().push(*m);
    }
    let mut previous_end: Option<u64> = None;
    let mut cuts = Vec::new();
    for v in epochs.values_mut() {
        v.sort_by_key(|m| m.1.seq);
        if v[0].1.seq != 0 {
            let tick = previous_end.unwrap_or(0).min(v[0].1.tick);
            let reason = format!(
                "the first {} {service} messages of {sender} (epoch {}) are not in the recording",
                v[0].1.seq, v[0].1.epoch
            );
            cuts.push((
                Cut {
                    tick,
                    reason,
                    segment: None,
                },
                None,
            ));
        }
        for w in v.windows(2) {
            if w[1].1.seq != w[0].1.seq + 1 {
                let reason = format!(
                    "{} {service} messages of {sender} after tick {} are not in the recording",
                    w[1].1.seq - w[0].1.seq - 1,
                    w[0].1.tick
                );
                let segment = (w[0].0 != w[1].0).then_some(w[0].0);
                let cut = Cut {
                    tick: w[0].1.tick,
                    reason,
                    segment: None,
                };
                cuts.push((cut, segment));
                break;
            }
        }
        previous_end = v.iter().map(|m| m.1.tick).max();
    }
    if let (Some(f), Some(newest)) = (last_damaged, epochs.values().last()) {
        if let Some(end) = newest.iter().filter(|m| m.0 == f).map(|m| m.1.tick).max() {
            let reason =
                format!("the last segment ends early: {service} of {sender} up to tick {end}");
            let cut = Cut {
                tick: end,
                reason,
                segment: None,
            };
            cuts.push((cut, Some(f)));
        }
    }
    cuts.into_iter().min_by_key(|(c, _)| c.tick)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(tick: u64, seq: u64, epoch: u64) -> Header {
        Header {
            tick,
            seq,
            epoch,
            stamp_ns: 0,
        }
    }

    #[test]
    fn a_complete_stream_has_no_cut_and_a_missing_seq_cuts_at_the_tick_before_it() {
        let whole: Vec<_> = (0..5).map(|i| (0, header(i, i, 1))).collect();
        assert_eq!(stream_cut("state", "plant", &whole, None), None);
        let mut gap = whole.clone();
        gap.remove(3);
        let (cut, segment) = stream_cut("state", "plant", &gap, None).unwrap();
        assert_eq!((cut.tick, segment), (2, None));
        assert!(
            cut.reason
                .contains("1 state messages of plant after tick 2"),
            "{}",
            cut.reason
        );
    }

    #[test]
    fn a_restart_starts_a_new_epoch_from_seq_0_and_a_late_start_is_a_cut() {
        let mut v: Vec<_> = (0..4).map(|i| (0, header(i, i, 1))).collect();
        v.extend((0..3).map(|i| (1, header(10 + i, i, 2))));
        assert_eq!(stream_cut("command", "controller.left", &v, None), None);
        v.retain(|m| !(m.1.epoch == 2 && m.1.seq == 0));
        let (cut, _) = stream_cut("command", "controller.left", &v, None).unwrap();
        assert_eq!(cut.tick, 3, "from the previous life's end");
    }

    #[test]
    fn a_damaged_last_segment_cuts_at_the_end_of_what_it_holds() {
        let v: Vec<_> = (0..6)
            .map(|i| (usize::from(i >= 3), header(i, i, 1)))
            .collect();
        assert_eq!(stream_cut("state", "plant", &v, Some(1)).unwrap().0.tick, 5);
        // A gap across two segments names the one that ends there.
        let mut gap = v.clone();
        gap.remove(3);
        assert_eq!(stream_cut("state", "plant", &gap, None).unwrap().1, Some(0));
        assert_eq!(stream_cut("state", "plant", &v, Some(2)), None, "not in it");
    }

    #[test]
    fn duplicates_of_a_restarted_loggers_history_are_dropped() {
        let mut rec = Recorded::default();
        let mut s = PlantState {
            header: header(4, 4, 1),
            ..PlantState::default()
        };
        let data = serde_json::to_vec(&s).unwrap();
        rec.message(0, topics::STATE, &data).unwrap();
        rec.message(1, topics::STATE, &data).unwrap();
        assert_eq!(rec.states.len(), 1);
        assert_eq!(rec.mode(), Mode::Lockstep);
        s.lateness_us = 12.0;
        s.header.seq = 5;
        rec.message(1, topics::STATE, &serde_json::to_vec(&s).unwrap())
            .unwrap();
        assert_eq!(rec.mode(), Mode::Realtime);
    }

    #[test]
    fn a_cut_names_the_service_and_the_sender_of_the_missing_messages() {
        let m = tandem_testkit::mission("cooperative");
        let mut rec = Recorded::default();
        for seq in [0, 1, 3] {
            let s = PlantState {
                header: header(seq, seq, 1),
                ..PlantState::default()
            };
            rec.message(0, topics::STATE, &serde_json::to_vec(&s).unwrap())
                .unwrap();
        }
        for seq in [0, 2] {
            let c = Command {
                header: header(seq, seq, 1),
                robot: 1,
                ..Command::default()
            };
            let data = serde_json::to_vec(&c).unwrap();
            rec.message(0, "/command/right", &data).unwrap();
        }
        let cut = rec.cut(&m).unwrap();
        assert_eq!(cut.tick, 0);
        assert!(
            cut.reason
                .contains("1 command messages of controller.right after tick 0"),
            "{}",
            cut.reason
        );
        rec.commands.clear();
        let cut = rec.cut(&m).unwrap();
        assert_eq!(cut.tick, 1);
        assert!(
            cut.reason.contains("state messages of plant"),
            "{}",
            cut.reason
        );
    }
}
