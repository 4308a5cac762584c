//! What the earlier segments of a run already hold, so that a restarted logger leaves out
//! of the history it receives what its predecessors wrote: the segments together hold every
//! message once.
//!
//! A message is known by its topic and its publish time, the sender's monotonic stamp
//! (`Header::stamp_ns`; one clock for every process of a host, so stamps of different
//! senders compare). A predecessor lost at most its unflushed part, under
//! [`FLUSH_INTERVAL`] old: only the tail of its segment, the last
//! [`WINDOW`] of stamps, needs reading. History older than that tail was recorded before.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::time::Duration;

use mcap::records::{ChunkHeader, Record};

use crate::{chunks, RecordError, FLUSH_INTERVAL};

/// How far back from a segment's newest stamp its messages are read: ten flush intervals,
/// so that the unflushed part of any predecessor is well inside.
pub const WINDOW: Duration = Duration::from_millis(10 * FLUSH_INTERVAL.as_millis() as u64);

/// The messages of earlier segments within [`WINDOW`] of their newest, by topic.
#[derive(Debug, Default)]
pub struct Recorded {
    /// Stamps older than this were recorded (or lost long before): not read.
    floor: u64,
    /// The newest stamp read: everything newer is new.
    newest: u64,
    stamps: HashMap<String, HashSet<u64>>,
}

impl Recorded {
    /// Reads the tails of `segments` (oldest first), newest segment first, back to
    /// [`WINDOW`] before the newest message. A segment cut short (a logger killed while
    /// writing) is read up to the cut.
    pub fn read(segments: &[PathBuf]) -> Result<Self, RecordError> {
        let mut r = Recorded::default();
        for path in segments.iter().rev() {
            let bytes = std::fs::read(path).map_err(|source| RecordError::File {
                path: path.clone(),
                source,
            })?;
            if r.read_segment(&bytes)? {
                break;
            }
        }
        Ok(r)
    }

    /// Whether the message of `topic` stamped `stamp` is already in an earlier segment.
    pub fn holds(&self, topic: &str, stamp: u64) -> bool {
        if self.newest == 0 || stamp > self.newest {
            return false;
        }
        stamp < self.floor || self.stamps.get(topic).is_some_and(|s| s.contains(&stamp))
    }

    /// Messages read from the tails.
    pub fn len(&self) -> usize {
        self.stamps.values().map(HashSet::len).sum()
    }

    /// Whether no message was read.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Reads one segment's tail; true when it reaches back past the floor (older segments
    /// are not needed).
    fn read_segment(&mut self, bytes: &[u8]) -> Result<bool, RecordError> {
        let chunks = chunks_of(bytes);
        let Some(first) = chunks.first() else {
            return Ok(false);
        };
        // Channels are written in the first chunk.
        let mut topics = HashMap::new();
        for_each_record(first, |r| {
            if let Record::Channel(c) = r {
                topics.insert(c.id, c.topic.clone());
            }
        });
        // Newest chunk first. A drain records topic by topic, so stamps in a chunk are not
        // in order: the newest stamp may be a chunk before the last.
        for chunk in chunks.iter().rev() {
            let mut messages = Vec::new();
            for_each_record(chunk, |r| {
                if let Record::Message { header, .. } = r {
                    messages.push((header.channel_id, header.publish_time));
                }
            });
            let Some(chunk_newest) = messages.iter().map(|m| m.1).max() else {
                continue;
            };
            self.newest = self.newest.max(chunk_newest);
            self.floor = self.newest.saturating_sub(WINDOW.as_nanos() as u64);
            for (channel, stamp) in messages {
                if let Some(topic) = topics.get(&channel) {
                    self.stamps.entry(topic.clone()).or_default().insert(stamp);
                }
            }
            if chunk_newest < self.floor {
                return Ok(true);
            }
        }
        Ok(false)
    }
}

/// The chunks of an MCAP file, up to the first damaged record.
fn chunks_of(bytes: &[u8]) -> Vec<(ChunkHeader, Vec<u8>)> {
    chunks::top_level(bytes)
        .map_while(Result::ok)
        .filter_map(|r| match r {
            Record::Chunk { header, data } => Some((header, data.into_owned())),
            _ => None,
        })
        .collect()
}

/// Calls `f` on the records of `chunk`, up to a damaged one.
fn for_each_record(chunk: &(ChunkHeader, Vec<u8>), mut f: impl FnMut(&Record<'_>)) {
    let Ok(opened) = chunks::open(&chunk.0, &chunk.1) else {
        return;
    };
    for r in chunks::records(&opened) {
        f(&r);
    }
}

/// The earlier segments of the segment `path` (`run.mcap`, `run.1.mcap`, ... before it),
/// oldest first.
pub fn earlier_segments(first: &Path, path: &Path) -> Vec<PathBuf> {
    let stem = first
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    std::iter::once(first.to_path_buf())
        .chain((1..).map(|n| first.with_file_name(format!("{stem}.{n}.mcap"))))
        .take_while(|p| p != path && p.exists())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Recorder;
    use tandem_messages::topics::Msg;
    use tandem_messages::PlantState;
    use tandem_testkit::WithHeader;

    const MS: u64 = 1_000_000;

    fn dir() -> PathBuf {
        let d = std::env::temp_dir().join(format!("tandem-resume-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn recorder(path: &Path) -> Recorder {
        Recorder::create(path, &tandem_testkit::mission("cooperative")).unwrap()
    }

    /// A state of tick `k`, sent at `k` ms (a 1 kHz run started at 1 s).
    fn state(k: u64) -> PlantState {
        tandem_testkit::state(k).with_stamp_ns(1_000 * MS + k * MS)
    }

    #[test]
    fn a_killed_segments_flushed_tail_is_held_and_nothing_newer() {
        let first = dir().join("killed.mcap");
        let mut rec = recorder(&first);
        for k in 0..2_000 {
            rec.record(Msg::State(&state(k))).unwrap();
            // Flushed every 100 ms, the last time after state 1499.
            if k % 100 == 99 && k < 1_500 {
                rec.flush().unwrap();
                rec.sync();
            }
        }
        // Killed: states 1500.. never reached the file.
        std::mem::forget(rec);
        let second = first.with_file_name("killed.1.mcap");
        let r = Recorded::read(&earlier_segments(&first, &second)).unwrap();
        let holds = |k| r.holds(crate::topics::STATE, state(k).header.stamp_ns);
        assert!((0..1_500).all(holds), "every flushed state");
        assert!(!(1_500..2_000).any(holds), "none of the unflushed");
        // Only the tail was read: ten flush intervals back from the newest.
        let read = r.stamps[crate::topics::STATE].len();
        assert!((1_001..=1_200).contains(&read), "{read}");
        assert!(!r.holds("/command/left", state(1_499).header.stamp_ns));
    }

    #[test]
    fn a_restarted_recorder_writes_only_what_the_earlier_segments_lack() {
        let first = dir().join("resumed.mcap");
        let mut rec = recorder(&first);
        (0..300).for_each(|k| rec.record(Msg::State(&state(k))).unwrap());
        rec.finish().unwrap();
        let second = first.with_file_name("resumed.1.mcap");
        let mut rec = recorder(&second);
        rec.resume(Recorded::read(&earlier_segments(&first, &second)).unwrap());
        // The history: the last 200 states again, then new ones.
        (100..500).for_each(|k| rec.record(Msg::State(&state(k))).unwrap());
        assert_eq!(rec.last_state_tick(), Some(499));
        rec.finish().unwrap();
        let ticks = |path: &Path| -> Vec<u64> {
            let bytes = std::fs::read(path).unwrap();
            mcap::MessageStream::new(&bytes)
                .unwrap()
                .map(|m| m.unwrap())
                .filter(|m| m.channel.topic == crate::topics::STATE)
                .map(|m| {
                    let v = crate::encoding::json_of(&m).unwrap();
                    crate::header_of(&v).unwrap().tick
                })
                .collect()
        };
        assert_eq!(ticks(&second), (300..500).collect::<Vec<_>>());
        assert_eq!(earlier_segments(&first, &first), Vec::<PathBuf>::new());
    }
}
