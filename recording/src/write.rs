//! Writing a run to an MCAP file: [`Recorder`] (the channels and their schemas, one
//! message at a time, flushed on time through the `sink`).

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions, Writer};
use serde::Serialize;
use tandem_messages::topics::{Msg, PLANT_STATE};
use tandem_messages::PlantState;
use tandem_missions::Mission;

use crate::channels::{ChannelSchema, Payloads};
use crate::foxglove::{self, Frames, Shown};
use crate::sink::{self, CompleteAtFlush};
use crate::throttle::Throttle;
use crate::topics::{self, Names};
use crate::{RecordError, Recorded, TopicFilter, FLUSH_INTERVAL, FLUSH_STATES, MISSION_METADATA};

/// The zstd level of a recording's chunks.
const ZSTD_LEVEL: u32 = 1;

struct Channel {
    id: u16,
    seq: u32,
}

type Result<T> = std::result::Result<T, RecordError>;

/// Writes one run to an MCAP file.
pub struct Recorder {
    writer: Writer<CompleteAtFlush>,
    channels: BTreeMap<String, Channel>,
    dt: f64,
    /// Shared so that a state's transforms borrow it while the writer writes them.
    frames: std::sync::Arc<Frames>,
    /// The scene, until the file's first state is written.
    scene: Option<serde_json::Value>,
    /// Bounds `/tf` to [`topics::TF_PERIOD_NS`] of simulated time.
    tf: Throttle,
    names: Arc<Names>,
    last_flush: Instant,
    messages: u64,
    last_state_tick: Option<u64>,
    /// Plant states written since the last flush.
    unflushed_states: u64,
    filter: TopicFilter,
    /// What earlier segments hold: not written again.
    recorded: Recorded,
    /// Tells when the file holds every flush (the write is on the sink's thread).
    written: Arc<sink::Written>,
    /// The message being written (reused: no allocation per message).
    buf: Vec<u8>,
}

impl Recorder {
    /// Creates `path` with every channel of `mission`'s run.
    pub fn create(path: &Path, mission: &Mission) -> Result<Self> {
        Self::create_filtered(path, mission, TopicFilter::all())
    }

    /// Creates `path` with the channels of `mission`'s run that `filter` keeps; messages of
    /// the others are not written.
    pub fn create_filtered(path: &Path, mission: &Mission, filter: TopicFilter) -> Result<Self> {
        let file = File::create(path).map_err(|source| RecordError::File {
            path: path.to_path_buf(),
            source,
        })?;
        let frames = Frames::of(mission);
        let scene = crate::scene::scene(mission, &frames);
        let sink = CompleteAtFlush::new(file);
        let written = sink.written();
        let writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            // Level 1, not the default 3: on a run's JSON in chunks of a flush it is both
            // smaller and about half the CPU (docs/BENCHMARKS.md, "Recording").
            .compression_level(ZSTD_LEVEL)
            .compression_threads(0) // small chunks: one thread is faster
            // Chunks are built in memory and reach the file whole, at a flush (see `sink`).
            .disable_seeking(true)
            .create(sink)?;
        let mut r = Self {
            writer,
            channels: BTreeMap::new(),
            dt: mission.dt,
            frames: std::sync::Arc::new(frames),
            scene: Some(scene),
            tf: Throttle::every(topics::TF_PERIOD_NS),
            names: Arc::new(Names::of(mission)),
            last_flush: Instant::now(),
            messages: 0,
            last_state_tick: None,
            unflushed_states: 0,
            filter,
            recorded: Recorded::default(),
            written,
            buf: Vec::new(),
        };
        for c in crate::channels::channels(&r.names, Payloads::Cdr)? {
            r.raw_channel(&c)?;
        }
        // Schemas and channels live in the first chunk: close it now so that even an early
        // death leaves a readable file.
        r.flush()?;
        Ok(r)
    }

    /// Stores the mission's config (its text, with the overrides applied) as MCAP metadata
    /// [`MISSION_METADATA`], so that a recording can be read back (`tandem plot`) without
    /// its config file.
    pub fn config(&mut self, file: &Path, overrides: &[String]) -> Result<()> {
        let text = std::fs::read_to_string(file).map_err(|source| RecordError::File {
            path: file.to_path_buf(),
            source,
        })?;
        let file = file.display().to_string();
        let text = tandem_missions::apply_overrides(&text, &file, overrides)?;
        let metadata = BTreeMap::from([
            ("file".to_string(), file),
            ("text".to_string(), text),
            ("overrides".to_string(), serde_json::to_string(overrides)?),
        ]);
        self.writer.write_metadata(&mcap::records::Metadata {
            name: MISSION_METADATA.to_string(),
            metadata,
        })?;
        self.flush()
    }

    fn raw_channel(&mut self, c: &ChannelSchema) -> Result<()> {
        if !self.filter.keeps(&c.topic) {
            return Ok(());
        }
        let schema_id =
            self.writer
                .add_schema(&c.schema_name, c.schema_encoding, c.schema.as_bytes())?;
        let id =
            self.writer
                .add_channel(schema_id, &c.topic, c.message_encoding, &BTreeMap::new())?;
        self.channels
            .insert(c.topic.to_string(), Channel { id, seq: 0 });
        Ok(())
    }

    fn tick_ns(&self, tick: u64) -> u64 {
        (tick as f64 * self.dt * 1e9).round() as u64
    }

    /// Writes `value` as JSON unless an earlier segment holds it; true when written.
    fn write_json(
        &mut self,
        topic: &str,
        tick: u64,
        stamp: u64,
        value: &impl Serialize,
    ) -> Result<bool> {
        self.write_with(topic, tick, stamp, |buf| {
            buf.clear();
            serde_json::to_writer(buf, value)
        })
    }

    /// Writes payload `msg` in CDR unless an earlier segment holds it; true when written.
    fn write_cdr(&mut self, topic: &str, msg: Msg<'_>) -> Result<bool> {
        let h = msg.header();
        self.write_with(topic, h.tick, h.stamp_ns, |buf| {
            msg.encode_cdr(buf);
            Ok(())
        })
    }

    /// Writes the message `encode` puts in the recorder's buffer. The publish time is the
    /// sender's stamp (the log time where there is none: the simulation).
    fn write_with(
        &mut self,
        topic: &str,
        tick: u64,
        stamp: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> serde_json::Result<()>,
    ) -> Result<bool> {
        let log_time = self.tick_ns(tick);
        let Some(ch) = self.channels.get_mut(topic) else {
            return Ok(false);
        };
        if self.recorded.holds(topic, stamp) {
            return Ok(false);
        }
        encode(&mut self.buf)?;
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id: ch.id,
                sequence: ch.seq,
                log_time,
                publish_time: if stamp == 0 { log_time } else { stamp },
            },
            &self.buf,
        )?;
        ch.seq = ch.seq.wrapping_add(1);
        self.messages += 1;
        Ok(true)
    }

    /// Leaves out what `recorded` (the earlier segments of the run) holds: a restarted
    /// logger's history then adds only what its predecessor had not written.
    pub fn resume(&mut self, recorded: Recorded) {
        self.recorded = recorded;
    }

    /// Writes `msg` on its channel: the table's, of its robot or controller. Topics the
    /// run does not record are left out. A plant state also writes its frame transforms
    /// on [`topics::TF`] (see [`Self::state`]); an event is written as a `foxglove.Log`.
    pub fn record(&mut self, msg: Msg<'_>) -> Result<()> {
        // The channel's name borrows the names while the writer changes.
        let names = Arc::clone(&self.names);
        let Some(channel) = names.channel(msg) else {
            return Ok(());
        };
        let h = *msg.header();
        match foxglove::shown(msg) {
            Shown::State(s) => self.state(channel, s),
            Shown::Event(e) => {
                let log = foxglove::log(self.tick_ns(h.tick), e);
                self.write_json(channel, h.tick, h.stamp_ns, &log)?;
                Ok(())
            }
            Shown::Plain => {
                self.write_cdr(channel, msg)?;
                Ok(())
            }
        }
    }

    /// The plant state, the frame transforms it implies (at most every
    /// [`topics::TF_PERIOD_NS`] of simulated time), and before the first one of the file the
    /// scene.
    fn state(&mut self, channel: &str, s: &PlantState) -> Result<()> {
        let (tick, stamp) = (s.header.tick, s.header.stamp_ns);
        if !self.write_cdr(channel, PLANT_STATE.msg(s))? {
            return Ok(());
        }
        self.last_state_tick = Some(tick);
        self.unflushed_states += 1;
        let ns = self.tick_ns(tick);
        if let Some(scene) = self.scene.take() {
            self.write_json(topics::SCENE, tick, stamp, &scene)?;
        }
        if self.channels.contains_key(topics::TF) && self.tf.admit(ns) {
            let frames = std::sync::Arc::clone(&self.frames);
            let transforms = frames.transforms(ns, s);
            self.write_json(topics::TF, tick, stamp, &transforms)?;
        }
        Ok(())
    }

    /// Ends the open chunk if the last flush is older than [`FLUSH_INTERVAL`] or
    /// [`FLUSH_STATES`] plant states were written since.
    pub fn flush_if_due(&mut self) -> Result<()> {
        if self.unflushed_states >= FLUSH_STATES || self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush()?;
        }
        Ok(())
    }

    /// Ends the open chunk now and writes it: the file on disk is a complete MCAP holding
    /// every message written so far.
    pub fn flush(&mut self) -> Result<()> {
        self.writer.flush()?;
        self.last_flush = Instant::now();
        self.unflushed_states = 0;
        Ok(())
    }

    /// Blocks until the file on disk holds every flush so far.
    pub fn sync(&self) {
        self.written.wait();
    }

    /// Tick of the last plant state written.
    pub fn last_state_tick(&self) -> Option<u64> {
        self.last_state_tick
    }

    /// Topics with at least one message written.
    pub fn topics_recorded(&self) -> usize {
        self.channels.values().filter(|c| c.seq > 0).count()
    }

    /// The MCAP topics of the file.
    pub fn topics(&self) -> impl Iterator<Item = &str> {
        self.channels.keys().map(String::as_str)
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the summary and closes the file.
    pub fn finish(self) -> Result<()> {
        let Self { mut writer, .. } = self;
        writer.finish()?;
        writer
            .into_inner()
            .close()
            .map_err(|e| RecordError::Mcap(e.into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::{Command, MissionPhase, PlantTiming};

    #[test]
    fn a_filtered_recording_has_only_the_matching_channels_and_their_messages() {
        let mission = tandem_testkit::mission("cooperative");
        let dir =
            std::env::temp_dir().join(format!("tandem-recording-write-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("filtered.mcap");
        let filter = TopicFilter::new(["/plant/*"]);
        let mut rec = Recorder::create_filtered(&path, &mission, filter).unwrap();
        let mut state = PlantState::default();
        state.header.tick = 3;
        rec.record(Msg::State(&state)).unwrap();
        rec.record(Msg::Command(&Command::default())).unwrap();
        rec.record(Msg::Phase(&MissionPhase::default())).unwrap();
        rec.record(Msg::Timing(&PlantTiming::default())).unwrap();
        assert_eq!(rec.messages(), 2);
        assert_eq!(rec.topics_recorded(), 2);
        rec.finish().unwrap();

        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let mut channels: Vec<String> =
            summary.channels.values().map(|c| c.topic.clone()).collect();
        channels.sort();
        assert_eq!(channels, [topics::STATE, "/plant/timing"]);
        let got: Vec<String> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap().channel.topic.clone())
            .collect();
        assert_eq!(got, [topics::STATE, "/plant/timing"]);
    }

    #[test]
    fn an_unfiltered_recording_has_every_channel() {
        let mission = tandem_testkit::mission("cooperative");
        let dir =
            std::env::temp_dir().join(format!("tandem-recording-write-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rec = Recorder::create(&dir.join("all.mcap"), &mission).unwrap();
        let topics: Vec<&str> = rec.topics().collect();
        for t in [topics::STATE, topics::TF, topics::EVENTS, "/command/left"] {
            assert!(topics.contains(&t), "{t} in {topics:?}");
        }
        rec.finish().unwrap();
    }

    #[test]
    fn each_channel_has_its_payloads_schema() {
        let mission = tandem_testkit::mission("cooperative");
        let dir =
            std::env::temp_dir().join(format!("tandem-recording-write-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("schemas.mcap");
        Recorder::create(&path, &mission).unwrap().finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let schemas: BTreeMap<String, String> = summary
            .channels
            .values()
            .map(|c| {
                let s = c.schema.as_ref().unwrap();
                (c.topic.clone(), s.name.clone())
            })
            .collect();
        let want = [
            ("/command/left", "tandem/msg/Command"),
            ("/command/right", "tandem/msg/Command"),
            ("/controller/left/status", "tandem/msg/ControllerStatus"),
            ("/controller/right/status", "tandem/msg/ControllerStatus"),
            ("/coop/request/left", "tandem/msg/CoopRequest"),
            ("/coop/request/right", "tandem/msg/CoopRequest"),
            ("/coop/velocity", "tandem/msg/CoopVelocity"),
            ("/events", "foxglove.Log"),
            ("/mission/phase", "tandem/msg/MissionPhase"),
            ("/plant/state", "tandem/msg/PlantState"),
            ("/plant/timing", "tandem/msg/PlantTiming"),
            ("/scene", "foxglove.SceneUpdate"),
            ("/tf", "foxglove.FrameTransforms"),
        ];
        let want: BTreeMap<String, String> = want
            .iter()
            .map(|(t, s)| (t.to_string(), s.to_string()))
            .collect();
        assert_eq!(schemas, want);
        let state = summary.channels.values().find(|c| c.topic == topics::STATE);
        let data = &state.unwrap().schema.as_ref().unwrap().data;
        let schema = tandem_messages::cdr::schema::<PlantState>();
        assert_eq!(data.as_ref(), schema.as_bytes());
        let state = state.unwrap();
        assert_eq!(state.message_encoding, "cdr");
        assert_eq!(state.schema.as_ref().unwrap().encoding, "ros2msg");
    }
}
