//! The first pass over a recording: what replay must know before it drives a process.
//! Which messages repeat others (a restarted logger's history), where the recording is
//! cut, the run's timing mode, how far out of tick order its messages come and how far
//! back an input names an older tick. It holds a few numbers per sender and life, never
//! the messages, so its memory does not grow with the recording.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use tandem_messages::topics::{Owned, TopicId};
use tandem_messages::{Header, Role, NO_COMMAND};
use tandem_missions::Mission;
use tandem_recording::read::for_each_message;
use tandem_recording::MissionSource;
use tandem_runtime::{Mode, Topology};

use crate::recorded::{topic_of, Cut, Damaged};
use crate::senders::Senders;
use crate::ReplayError;

/// What the first pass found.
#[derive(Clone, Debug, Default)]
pub struct Survey {
    /// The files read, in order.
    pub files: Vec<PathBuf>,
    /// The mission config the recorder stored.
    pub mission: Option<MissionSource>,
    /// Segments that ended early.
    pub damaged: Vec<Damaged>,
    /// Where messages are missing, if anywhere (the earliest such tick).
    pub cut: Option<Cut>,
    /// The run's timing mode: the real-time plant stamps each state with its step's
    /// lateness behind the deadline (never exactly zero on a real clock), lockstep with 0.
    pub mode: Mode,
    /// The plant states read (duplicates dropped).
    pub states: u64,
    /// How many ticks behind the newest tick read a message came, at most (the second
    /// pass waits that long before it takes a tick as complete).
    pub disorder: u64,
    /// How many ticks back an input names an older tick, at most (a status's phase, a
    /// state's commands and phase): how long the second pass keeps a tick.
    pub reach: u64,
    /// Messages read (duplicates dropped).
    pub messages: u64,
    /// Per life (epoch) of the phase owner, the tick of its first phase (seq 0), if
    /// recorded: a restarted owner resumes from the state of that tick.
    pub phase_starts: BTreeMap<u64, u64>,
}

/// What the first pass reads of each message: its header and the ticks it names.
#[derive(Default, Deserialize)]
struct Head {
    header: Header,
    #[serde(default)]
    robot: Option<u32>,
    #[serde(default)]
    controller: Option<u32>,
    #[serde(default)]
    lateness_us: f64,
    #[serde(default)]
    phase_tick: Option<u64>,
    #[serde(default)]
    command_tick: Option<Vec<u64>>,
    #[serde(default)]
    phase: Option<Named>,
}

impl Head {
    /// What the JSON of `payload` gives (a state's commands' ticks up to the last in use,
    /// as its JSON trims them).
    fn of(payload: &Owned) -> Self {
        let m = payload.as_msg();
        let mut head = Head {
            header: *m.header(),
            robot: m.robot(),
            controller: m.controller(),
            ..Head::default()
        };
        match payload {
            Owned::State(s) => {
                head.lateness_us = s.lateness_us;
                let used = s.command_tick.iter().rposition(|&c| c != 0);
                head.command_tick = Some(s.command_tick[..used.map_or(0, |i| i + 1)].to_vec());
                head.phase = Some(Named {
                    header: s.phase.header,
                });
            }
            Owned::Status(s) => head.phase_tick = Some(s.phase_tick),
            _ => {}
        }
        head
    }
}

/// A payload inside another, by its header.
#[derive(Deserialize)]
struct Named {
    header: Header,
}

/// Seqs seen of one life on one service: disjoint runs, each with the (file, tick) of
/// its first and last message.
#[derive(Clone, Debug, Default)]
struct Life {
    runs: BTreeMap<u64, Run>,
    max_tick: u64,
    /// The newest file that holds its messages, and its last tick there.
    last_file: Option<(usize, u64)>,
}

#[derive(Clone, Copy, Debug)]
struct Run {
    end: u64,
    first: (usize, u64),
    last: (usize, u64),
}

impl Life {
    /// Takes seq `seq` read from `file` at `tick`; false when it was seen already.
    fn insert(&mut self, seq: u64, at: (usize, u64)) -> bool {
        let before = self.runs.range(..=seq).next_back().map(|(&s, r)| (s, *r));
        if before.is_some_and(|(_, r)| r.end >= seq) {
            return false;
        }
        let joins_before = before.filter(|(_, r)| r.end.checked_add(1) == Some(seq));
        let after = seq.checked_add(1).and_then(|n| self.runs.get(&n)).copied();
        let mut run = Run {
            end: seq,
            first: at,
            last: at,
        };
        let mut start = seq;
        if let Some((s, r)) = joins_before {
            start = s;
            run.first = r.first;
        }
        if let Some(a) = after {
            self.runs.remove(&(seq + 1));
            run.end = a.end;
            run.last = a.last;
        }
        self.runs.insert(start, run);
        self.max_tick = self.max_tick.max(at.1);
        self.last_file = match self.last_file {
            Some((f, t)) if f == at.0 => Some((f, t.max(at.1))),
            Some((f, _)) if f > at.0 => self.last_file,
            _ => Some(at),
        };
        true
    }
}

/// The cuts of one sender's service, life by life, as [`Streams::cut`] weighs them.
fn stream_cuts(
    service: &str,
    sender: &str,
    lives: &BTreeMap<u64, Life>,
    last_damaged: Option<usize>,
) -> Vec<(Cut, Option<usize>)> {
    let mut previous_end: Option<u64> = None;
    let mut cuts = Vec::new();
    for (epoch, life) in lives {
        let mut runs = life.runs.iter();
        let Some((&lo, first)) = runs.next() else {
            continue;
        };
        if lo != 0 {
            let reason = format!(
                "the first {lo} {service} messages of {sender} (epoch {epoch}) are not in the recording"
            );
            let tick = previous_end.unwrap_or(0).min(first.first.1);
            cuts.push((
                Cut {
                    tick,
                    reason,
                    segment: None,
                },
                None,
            ));
        }
        if let Some((&next, after)) = runs.next() {
            let reason = format!(
                "{} {service} messages of {sender} after tick {} are not in the recording",
                next - first.end - 1,
                first.last.1
            );
            let segment = (first.last.0 != after.first.0).then_some(first.last.0);
            let cut = Cut {
                tick: first.last.1,
                reason,
                segment: None,
            };
            cuts.push((cut, segment));
        }
        previous_end = Some(life.max_tick);
    }
    if let (Some(f), Some(newest)) = (last_damaged, lives.values().last()) {
        if let Some((_, end)) = newest.last_file.filter(|l| l.0 == f) {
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
    cuts
}

/// Every sender's services, life by life, and what the messages said so far. Pure: fed
/// one message header at a time.
pub struct Streams {
    senders: Senders,
    /// Senders by index: the plant, the coordinator, the phase owner, each controller.
    roles: Vec<Role>,
    lives: BTreeMap<(&'static str, usize), BTreeMap<u64, Life>>,
    newest: Option<u64>,
    survey: Survey,
    /// The newest state tick of each file.
    last_state: Vec<Option<u64>>,
    realtime: bool,
}

impl Streams {
    /// Empty, for `mission`'s run.
    pub fn new(mission: &Mission) -> Self {
        let topo = Topology::of(mission);
        let mut roles = vec![Role::Plant, Role::Coordinator, topo.phase_owner()];
        roles.extend(topo.controller_roles());
        Self {
            senders: Senders::of(mission),
            roles,
            lives: BTreeMap::new(),
            newest: None,
            survey: Survey::default(),
            last_state: Vec::new(),
            realtime: false,
        }
    }

    /// Takes one message of `topic` read from `file`; false when it repeats one read
    /// before (and is not counted).
    fn message(&mut self, file: usize, topic: TopicId, head: &Head) -> bool {
        let h = head.header;
        let sender = self
            .senders
            .of_parts(topic, head.robot, head.controller)
            .and_then(|r| self.roles.iter().position(|x| x == r))
            .unwrap_or(usize::MAX);
        let service = topic.name().rsplit('/').next().unwrap_or_default();
        let life = self
            .lives
            .entry((service, sender))
            .or_default()
            .entry(h.epoch)
            .or_default();
        if !life.insert(h.seq, (file, h.tick)) {
            return false;
        }
        let s = &mut self.survey;
        s.messages += 1;
        if let Some(newest) = self.newest {
            s.disorder = s.disorder.max(newest.saturating_sub(h.tick));
        }
        self.newest = self.newest.max(Some(h.tick));
        let back = |t: u64| h.tick.saturating_sub(t);
        if let Some(p) = head.phase_tick {
            s.reach = s.reach.max(back(p));
        }
        if let Some(p) = &head.phase {
            s.reach = s.reach.max(back(p.header.tick));
        }
        for &c in head
            .command_tick
            .iter()
            .flatten()
            .filter(|&&c| c != NO_COMMAND)
        {
            s.reach = s.reach.max(back(c));
        }
        if topic == TopicId::Phase && h.seq == 0 {
            s.phase_starts.insert(h.epoch, h.tick);
        }
        if topic == TopicId::State {
            s.states += 1;
            self.realtime |= head.lateness_us != 0.0;
            if self.last_state.len() <= file {
                self.last_state.resize(file + 1, None);
            }
            self.last_state[file] = self.last_state[file].max(Some(h.tick));
        }
        true
    }

    /// The survey, once every file is read (`truncated`: the files that ended early).
    fn finish(mut self, files: Vec<PathBuf>, truncated: &[PathBuf]) -> Survey {
        let damaged: Vec<Damaged> = truncated
            .iter()
            .map(|f| {
                let i = files.iter().position(|g| g == f);
                Damaged {
                    file: f.clone(),
                    last_state_tick: i.and_then(|i| self.last_state.get(i).copied().flatten()),
                }
            })
            .collect();
        let last_damaged = damaged
            .iter()
            .any(|d| files.last() == Some(&d.file))
            .then(|| files.len() - 1);
        let names: Vec<String> = self.roles.iter().map(ToString::to_string).collect();
        self.survey.cut = self
            .lives
            .iter()
            .flat_map(|((service, sender), lives)| {
                let name = names.get(*sender).map_or("?", String::as_str);
                stream_cuts(service, name, lives, last_damaged)
                    .into_iter()
                    .min_by_key(|(c, _)| c.tick)
            })
            .min_by_key(|(c, _)| c.tick)
            .map(|(mut c, file)| {
                c.segment = file.and_then(|f| files.get(f).cloned());
                c
            });
        self.survey.mode = if self.realtime {
            Mode::Realtime
        } else {
            Mode::Lockstep
        };
        self.survey.damaged = damaged;
        self.survey.files = files;
        self.survey
    }
}

/// The first pass over the run at `path` (a run directory or one MCAP file) for
/// `mission`.
pub fn survey(path: &Path, mission: &Mission) -> Result<Survey, ReplayError> {
    let mut streams = Streams::new(mission);
    let seg = for_each_message(path, |file, channel, _, data| {
        let Some(topic) = topic_of(channel) else {
            return Ok(());
        };
        let head = match data.cdr_payload(topic)? {
            Some(p) => Head::of(&p),
            None => serde_json::from_slice(data.bytes)?,
        };
        streams.message(file, topic, &head);
        Ok(())
    })?;
    let mut survey = streams.finish(seg.files, &seg.truncated);
    survey.mission = seg.mission;
    if survey.states == 0 {
        return Err(ReplayError::Empty(path.to_path_buf()));
    }
    Ok(survey)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(tick: u64) -> (usize, u64) {
        (0, tick)
    }

    /// A life that read `seqs` (seq i at tick i, segment `file_of(i)`).
    fn life(seqs: impl IntoIterator<Item = u64>, file_of: impl Fn(u64) -> usize) -> Life {
        let mut l = Life::default();
        for s in seqs {
            l.insert(s, (file_of(s), s));
        }
        l
    }

    fn cuts(lives: &[(u64, Life)], damaged: Option<usize>) -> Vec<(Cut, Option<usize>)> {
        let lives: BTreeMap<u64, Life> = lives.iter().cloned().collect();
        stream_cuts("state", "plant", &lives, damaged)
    }

    #[test]
    fn a_seq_read_twice_is_a_repeat_and_runs_join_out_of_order() {
        let mut l = Life::default();
        assert!(l.insert(0, at(0)));
        assert!(l.insert(2, at(2)));
        assert!(!l.insert(0, at(0)));
        assert_eq!(l.runs.len(), 2);
        assert!(l.insert(1, at(1)));
        assert_eq!(l.runs.len(), 1, "{:?}", l.runs);
        assert!(!l.insert(2, at(2)));
        assert_eq!(l.runs[&0].last, at(2));
    }

    #[test]
    fn a_complete_stream_has_no_cut_and_a_missing_seq_cuts_at_the_tick_before_it() {
        assert!(cuts(&[(1, life(0..5, |_| 0))], None).is_empty());
        let gap = life((0..5).filter(|&s| s != 3), |_| 0);
        let c = cuts(&[(1, gap)], None);
        assert_eq!((c[0].0.tick, c[0].1), (2, None));
        assert!(
            c[0].0
                .reason
                .contains("1 state messages of plant after tick 2"),
            "{}",
            c[0].0.reason
        );
    }

    #[test]
    fn a_restart_starts_a_new_life_from_seq_0_and_a_late_start_is_a_cut() {
        let old = life(0..4, |_| 0);
        let mut new = Life::default();
        for i in 0..3 {
            new.insert(i, (1, 10 + i));
        }
        assert!(cuts(&[(1, old.clone()), (2, new)], None).is_empty());
        let mut late = Life::default();
        for i in 1..3 {
            late.insert(i, (1, 10 + i));
        }
        let c = cuts(&[(1, old), (2, late)], None);
        assert_eq!(c[0].0.tick, 3, "from the previous life's end");
    }

    #[test]
    fn a_damaged_last_segment_cuts_at_the_end_of_what_it_holds() {
        let split = |s: u64| usize::from(s >= 3);
        let c = cuts(&[(1, life(0..6, split))], Some(1));
        assert_eq!((c[0].0.tick, c[0].1), (5, Some(1)));
        // A gap across two segments names the one that ends there.
        let gap = life((0..6).filter(|&s| s != 3), split);
        assert_eq!(cuts(&[(1, gap)], None)[0].1, Some(0));
        assert!(
            cuts(&[(1, life(0..6, split))], Some(2)).is_empty(),
            "not in it"
        );
    }

    fn head(tick: u64, seq: u64) -> Head {
        Head {
            header: Header {
                tick,
                seq,
                epoch: 1,
                stamp_ns: 0,
            },
            robot: None,
            controller: None,
            lateness_us: 0.0,
            phase_tick: None,
            command_tick: None,
            phase: None,
        }
    }

    #[test]
    fn disorder_reach_mode_and_repeats_are_measured() {
        let m = tandem_testkit::mission("cooperative");
        let mut s = Streams::new(&m);
        assert!(s.message(0, TopicId::State, &head(10, 0)));
        assert!(s.message(0, TopicId::State, &head(11, 1)));
        assert!(!s.message(1, TopicId::State, &head(10, 0)), "a repeat");
        let mut status = head(8, 0);
        status.controller = Some(0);
        status.phase_tick = Some(5);
        assert!(s.message(1, TopicId::Status, &status));
        let mut late = head(12, 2);
        late.lateness_us = 3.0;
        late.command_tick = Some(vec![9, NO_COMMAND]);
        assert!(s.message(1, TopicId::State, &late));
        let v = s.finish(vec!["a".into(), "b".into()], &[]);
        assert_eq!((v.states, v.messages), (3, 4));
        assert_eq!((v.disorder, v.reach), (3, 3));
        assert_eq!(v.mode, Mode::Realtime);
        assert_eq!(v.cut, None);
    }

    #[test]
    fn a_cut_names_the_service_and_the_sender_of_the_missing_messages() {
        let m = tandem_testkit::mission("cooperative");
        let mut s = Streams::new(&m);
        for seq in [0, 1, 3] {
            s.message(0, TopicId::State, &head(seq, seq));
        }
        for seq in [0, 2] {
            let mut c = head(seq, seq);
            c.robot = Some(1);
            s.message(0, TopicId::Command, &c);
        }
        let cut = s.finish(vec!["a".into()], &[]).cut.unwrap();
        assert_eq!(cut.tick, 0);
        assert!(
            cut.reason
                .contains("1 command messages of controller.right after tick 0"),
            "{}",
            cut.reason
        );
    }
}
