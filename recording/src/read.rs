//! Reading a recording back: the MCAP files of a run (every logger segment), the messages
//! of each topic in tick order, and the mission config the recorder stored.
//!
//! The recorder writes the payloads of `tandem-messages` in CDR, and they read back from it
//! ([`crate::encoding`]); a recording of tandem before CDR holds JSON, which reads too
//! (`Deserialize`, with defaults for fields an older recording lacks).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use tandem_messages::topics::TopicId;
use tandem_messages::{
    ControllerStatus, CoopRequest, CoopVelocity, MissionPhase, PlantState, PlantTiming,
};
use tandem_missions::Mission;

use crate::encoding::{Data, DecodeError, Encoding};
use crate::{topics, MISSION_METADATA};

/// Why a recording could not be read, naming the file and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// A file or directory could not be read or listed.
    #[error("{what} {}", .path.display())]
    File {
        /// `reading`, `listing`.
        what: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The input is not a recording.
    #[error("{}: {expected}", .path.display())]
    NotARecording {
        /// The file or directory given.
        path: PathBuf,
        /// What it is not, and what was expected.
        expected: String,
    },
    /// A recorded message is not the payload its topic carries.
    #[error("{}: a {topic} message at t = {t} s", .path.display())]
    Message {
        /// The file.
        path: PathBuf,
        /// Its topic.
        topic: String,
        /// Its log time (s).
        t: f64,
        /// The decoding error.
        #[source]
        source: DecodeError,
    },
    /// A run directory's `run.json` is not JSON of a run.
    #[error("{}: not JSON", .path.display())]
    RunJson {
        /// The run.json file.
        path: PathBuf,
        /// The decoding error.
        #[source]
        source: serde_json::Error,
    },
    /// The mission config (given, stored in the recording, or named by run.json).
    #[error("{context}")]
    Mission {
        /// Where the config came from.
        context: &'static str,
        /// The config error (file, line, column, key).
        #[source]
        source: tandem_missions::ConfigError,
    },
}

type Result<T> = std::result::Result<T, ReadError>;

/// The mission config a recorder stored (see [`Recorder::config`](crate::Recorder::config)).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MissionSource {
    /// The file it was read from.
    pub file: String,
    /// Its text, overrides applied.
    pub text: String,
}

impl MissionSource {
    /// The mission, with further `key=value` overrides.
    pub fn mission(&self, overrides: &[String]) -> Result<Mission> {
        Mission::parse(&self.text, &self.file, overrides).map_err(|source| ReadError::Mission {
            context: "the mission config stored in the recording",
            source,
        })
    }
}

/// One message with its log time (simulated time, s).
#[derive(Clone, Debug)]
pub struct Stamped<T> {
    /// Log time: the simulated time of the message's tick (s).
    pub t: f64,
    /// The message.
    pub msg: T,
}

/// Everything of one run that the figures use, each topic in tick order.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// The files read, in order.
    pub files: Vec<PathBuf>,
    /// The mission config the recorder stored (none in a recording without it).
    pub mission: Option<MissionSource>,
    /// `/plant/state`: the plant state of every tick.
    pub states: Vec<Stamped<PlantState>>,
    /// `/mission/phase`: the phase owner's phase of every tick.
    pub phases: Vec<Stamped<MissionPhase>>,
    /// Per controller name.
    pub statuses: BTreeMap<String, Vec<Stamped<ControllerStatus>>>,
    /// Per robot name.
    pub requests: BTreeMap<String, Vec<Stamped<CoopRequest>>>,
    /// The coordinator's cooperative velocities (cooperative actions only).
    pub coop: Vec<Stamped<CoopVelocity>>,
    /// The plant's timing statistics of a real-time run (published when it stops).
    pub timing: Option<PlantTiming>,
    /// Files that ended early (a killed logger's segment): read up to the damage.
    pub truncated: Vec<PathBuf>,
}

/// The MCAP files of `path`: a run directory's `run.mcap` and its segments `run.<n>.mcap`
/// (a restarted logger's), in order; or the one file given.
pub fn files_of(path: &Path) -> Result<Vec<PathBuf>> {
    if !path.exists() {
        return Err(not_a_recording(
            path,
            "no such file or directory (expected a run directory or an .mcap file)",
        ));
    }
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let first = path.join("run.mcap");
    if !first.is_file() {
        return Err(not_a_recording(
            path,
            "not a run directory (expected run.mcap in it, as `tandem launch` writes)",
        ));
    }
    let mut segments: Vec<(u64, PathBuf)> = std::fs::read_dir(path)
        .map_err(|source| ReadError::File {
            what: "listing",
            path: path.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let n = name
                .strip_prefix("run.")?
                .strip_suffix(".mcap")?
                .parse()
                .ok()?;
            Some((n, e.path()))
        })
        .collect();
    segments.sort();
    Ok(std::iter::once(first)
        .chain(segments.into_iter().map(|(_, p)| p))
        .collect())
}

/// What reading a recording's files found besides their messages.
#[derive(Clone, Debug, Default)]
pub struct Segments {
    /// The files read, in order.
    pub files: Vec<PathBuf>,
    /// The mission config the recorder stored (the first found).
    pub mission: Option<MissionSource>,
    /// Files that ended early (a killed logger's segment): read up to the damage.
    pub truncated: Vec<PathBuf>,
}

/// Calls `on(file index, topic, log time (s), data)` for every message of every file
/// of `path` (see [`files_of`]), in file order: the one MCAP reader of the project
/// ([`Recording::read`] keeps what the figures use; `tandem replay` reads every message
/// with it, epochs and all).
pub fn for_each_message(
    path: &Path,
    mut on: impl FnMut(usize, &str, f64, Data<'_>) -> std::result::Result<(), DecodeError>,
) -> Result<Segments> {
    let mut seg = Segments::default();
    for (i, file) in files_of(path)?.iter().enumerate() {
        read_file(file, &mut seg, &mut |topic, t, data| on(i, topic, t, data))?;
    }
    Ok(seg)
}

/// The mission config stored in the first file of `path` (see [`files_of`]), read from its
/// metadata records alone (they are outside the chunks): what a reader needs before the
/// messages.
pub fn stored_mission(path: &Path) -> Result<Option<MissionSource>> {
    let Some(file) = files_of(path)?.into_iter().next() else {
        return Ok(None);
    };
    let reader = open_mcap(&file)?;
    let mut found = None;
    // Ends at the first config: `Err(())` stops the reading, nothing failed.
    let _ = crate::chunks::for_each_record(reader, |r| match r {
        mcap::records::Record::Metadata(m) if m.name == MISSION_METADATA => {
            found = (|| {
                Some(MissionSource {
                    file: m.metadata.get("file")?.clone(),
                    text: m.metadata.get("text")?.clone(),
                })
            })();
            if found.is_some() {
                Err(())
            } else {
                Ok(())
            }
        }
        _ => Ok(()),
    });
    Ok(found)
}

/// Takes one message: topic, log time (s), data.
type OnMessage<'a> = dyn FnMut(&str, f64, Data<'_>) -> std::result::Result<(), DecodeError> + 'a;

/// `file` opened after its magic, which is checked: an error names it if it is no MCAP file.
fn open_mcap(file: &Path) -> Result<std::io::BufReader<std::fs::File>> {
    use std::io::Read;
    let reading = |source| ReadError::File {
        what: "reading",
        path: file.to_path_buf(),
        source,
    };
    let mut reader = std::io::BufReader::new(std::fs::File::open(file).map_err(reading)?);
    let mut magic = [0u8; 8];
    match reader.read_exact(&mut magic) {
        Ok(()) if magic == *mcap::MAGIC => Ok(reader),
        Err(e) if e.kind() != std::io::ErrorKind::UnexpectedEof => Err(reading(e)),
        _ => Err(not_a_recording(file, "not an MCAP file (bad magic)")),
    }
}

fn read_file(file: &Path, seg: &mut Segments, on: &mut OnMessage<'_>) -> Result<()> {
    let reader = open_mcap(file)?;
    let mut schemas: BTreeMap<u16, (String, Vec<u8>)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (String, Encoding)> = BTreeMap::new();
    let whole = crate::chunks::for_each_record(reader, |record| {
        match record {
            mcap::records::Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, data.into_owned()));
            }
            mcap::records::Record::Channel(c) => {
                let (name, schema) = schemas
                    .get(&c.schema_id)
                    .map_or(("", &[][..]), |(n, d)| (n.as_str(), d.as_slice()));
                let topic = topics::parse(&c.topic).map(|(t, _)| t);
                let encoding = Encoding::of_channel(topic, &c.message_encoding, name, schema);
                channels.insert(c.id, (c.topic, encoding));
            }
            mcap::records::Record::Metadata(m) if m.name == MISSION_METADATA => {
                if let (Some(f), Some(t)) = (m.metadata.get("file"), m.metadata.get("text")) {
                    seg.mission.get_or_insert(MissionSource {
                        file: f.clone(),
                        text: t.clone(),
                    });
                }
            }
            mcap::records::Record::Message { header, data } => {
                let Some((topic, encoding)) = channels.get(&header.channel_id) else {
                    return Ok(());
                };
                let t = header.log_time as f64 * 1e-9;
                let data = Data {
                    bytes: &data,
                    encoding,
                };
                on(topic, t, data).map_err(|source| ReadError::Message {
                    path: file.to_path_buf(),
                    topic: topic.clone(),
                    t,
                    source,
                })?;
            }
            _ => {}
        }
        Ok(())
    })?;
    // A killed logger leaves a file without its end: what came before is kept.
    if !whole {
        seg.truncated.push(file.to_path_buf());
    }
    seg.files.push(file.to_path_buf());
    Ok(())
}

impl Recording {
    /// Reads a run directory or one MCAP file.
    pub fn read(path: &Path) -> Result<Self> {
        let mut rec = Recording::default();
        let seg = for_each_message(path, |_, topic, t, data| rec.message(topic, t, data))?;
        rec.files = seg.files;
        rec.mission = seg.mission;
        rec.truncated = seg.truncated;
        rec.finish();
        if rec.states.is_empty() {
            return Err(not_a_recording(
                path,
                &format!(
                    "no {} messages: not a tandem recording (expected the channels `tandem sim --record` and `tandem launch` write)",
                    topics::STATE
                ),
            ));
        }
        Ok(rec)
    }

    fn message(
        &mut self,
        channel: &str,
        t: f64,
        data: Data<'_>,
    ) -> std::result::Result<(), DecodeError> {
        let Some((topic, who)) = topics::parse(channel) else {
            return Ok(());
        };
        // The figures' topics, each into its own vector.
        match topic {
            TopicId::State => self.states.push(Stamped {
                t,
                msg: data.decode()?,
            }),
            TopicId::Phase => self.phases.push(Stamped {
                t,
                msg: data.decode()?,
            }),
            TopicId::Velocity => self.coop.push(Stamped {
                t,
                msg: data.decode()?,
            }),
            TopicId::Timing => self.timing = Some(data.decode()?),
            TopicId::Request => {
                let v = self.requests.entry(who.to_string()).or_default();
                v.push(Stamped {
                    t,
                    msg: data.decode()?,
                });
            }
            TopicId::Status => {
                let v = self.statuses.entry(who.to_string()).or_default();
                v.push(Stamped {
                    t,
                    msg: data.decode()?,
                });
            }
            _ => {}
        }
        Ok(())
    }

    /// Tick order, one message per tick: segments overlap by the last sample of each topic
    /// that a restarted logger receives as history.
    fn finish(&mut self) {
        fn dedup<T>(v: &mut Vec<Stamped<T>>, tick: impl Fn(&T) -> u64) {
            v.sort_by_key(|s| tick(&s.msg));
            v.dedup_by_key(|s| tick(&s.msg));
        }
        dedup(&mut self.states, |m| m.header.tick);
        dedup(&mut self.phases, |m| m.header.tick);
        dedup(&mut self.coop, |m| m.header.tick);
        for v in self.statuses.values_mut() {
            dedup(v, |m| m.header.tick);
        }
        for v in self.requests.values_mut() {
            dedup(v, |m| m.header.tick);
        }
    }

    /// The mission: `config` if given, else the config stored in the recording, else the
    /// one a run directory's `run.json` names; `overrides` applied to it.
    pub fn mission(
        &self,
        path: &Path,
        config: Option<&Path>,
        overrides: &[String],
    ) -> Result<Mission> {
        let load = |c: &Path| {
            Mission::load(c, overrides).map_err(|source| ReadError::Mission {
                context: "the mission config",
                source,
            })
        };
        if let Some(c) = config {
            return load(c);
        }
        if let Some(m) = &self.mission {
            return m.mission(overrides);
        }
        let run_json = path.join("run.json");
        if let Ok(text) = std::fs::read_to_string(&run_json) {
            /// The one field of run.json needed here.
            #[derive(serde::Deserialize)]
            struct RunConfig {
                config: Option<PathBuf>,
            }
            let run: RunConfig =
                serde_json::from_str(&text).map_err(|source| ReadError::RunJson {
                    path: run_json.clone(),
                    source,
                })?;
            if let Some(c) = run.config {
                return load(&c);
            }
        }
        Err(not_a_recording(
            path,
            "the recording does not carry its mission config (recorded by an older tandem); pass --config CONFIG",
        ))
    }
}

fn not_a_recording(path: &Path, expected: &str) -> ReadError {
    ReadError::NotARecording {
        path: path.to_path_buf(),
        expected: expected.to_string(),
    }
}
