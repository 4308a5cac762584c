//! How a recorded message is encoded, and decoding it: the payloads in CDR with their
//! ros2msg schemas (what the recorder writes), or JSON (the live view, `/tf`, `/scene`,
//! the events, and recordings of tandem before CDR, which still read).

use serde::de::DeserializeOwned;
use tandem_messages::cdr::{self, Cdr, CdrError};
use tandem_messages::topics::{Owned, Topic, TopicId, Visit};
use tandem_messages::Payload;

/// The encoding of a channel's messages.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// JSON (schema encoding `jsonschema`).
    Json,
    /// CDR with this build's ros2msg schema of the channel's payload.
    Cdr,
    /// Messages this build does not read, and why.
    Refused(Refusal),
}

/// Why a channel's messages are not read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// CDR with another schema than this build's: another version of the payload.
    #[error(
        "recorded as {schema} with another layout than this build's (another version of \
         tandem wrote it; that version reads it)"
    )]
    OtherLayout {
        /// The recorded schema's name.
        schema: String,
    },
    /// CDR on a channel that carries no payload of tandem.
    #[error("CDR on a channel of no tandem payload")]
    NoPayload,
    /// An encoding this build does not read.
    #[error("message encoding `{0}`: this build reads `cdr` and `json`")]
    Unknown(String),
}

impl Encoding {
    /// The encoding of a channel on `topic` (None: a channel of no payload, `/tf`) whose
    /// messages are `message_encoding`, with a schema named `schema_name` of `schema` text.
    pub fn of_channel(
        topic: Option<TopicId>,
        message_encoding: &str,
        schema_name: &str,
        schema: &[u8],
    ) -> Self {
        match (message_encoding, topic) {
            ("json", _) => Encoding::Json,
            ("cdr", None) => Encoding::Refused(Refusal::NoPayload),
            ("cdr", Some(t)) if t.visit(CdrSchema).1.as_bytes() == schema => Encoding::Cdr,
            ("cdr", Some(_)) => Encoding::Refused(Refusal::OtherLayout {
                schema: schema_name.to_string(),
            }),
            (other, _) => Encoding::Refused(Refusal::Unknown(other.to_string())),
        }
    }
}

/// Why a recorded message could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// Not the JSON of its payload.
    #[error("not the JSON of its payload")]
    Json(#[from] serde_json::Error),
    /// Not the CDR of its payload.
    #[error("not the CDR of its payload")]
    Cdr(#[from] CdrError),
    /// Its channel is not read.
    #[error(transparent)]
    Refused(#[from] Refusal),
    /// The reader stopped (its own reason, not the message's).
    #[error("{0}")]
    Stopped(String),
}

/// One recorded message's bytes and how they are encoded.
#[derive(Clone, Copy, Debug)]
pub struct Data<'a> {
    /// The bytes.
    pub bytes: &'a [u8],
    /// Their encoding.
    pub encoding: &'a Encoding,
}

impl Data<'_> {
    /// The payload `T`.
    pub fn decode<T: DeserializeOwned + Cdr>(&self) -> Result<T, DecodeError> {
        match self.encoding {
            Encoding::Json => Ok(serde_json::from_slice(self.bytes)?),
            Encoding::Cdr => Ok(cdr::decode(self.bytes)?),
            Encoding::Refused(r) => Err(r.clone().into()),
        }
    }

    /// The payload of `topic` if the message is CDR (None: JSON, which a caller reads
    /// with [`Self::decode`] or as it is).
    pub fn cdr_payload(&self, topic: TopicId) -> Result<Option<Owned>, DecodeError> {
        match self.encoding {
            Encoding::Cdr => Ok(Some(Owned::decode_cdr(topic, self.bytes)?)),
            Encoding::Json => Ok(None),
            Encoding::Refused(r) => Err(r.clone().into()),
        }
    }

    /// The message as JSON: as recorded, or its payload's JSON (the same fields).
    pub fn json(&self, topic: Option<TopicId>) -> Result<serde_json::Value, DecodeError> {
        match (self.encoding, topic) {
            (Encoding::Json, _) => Ok(serde_json::from_slice(self.bytes)?),
            (Encoding::Cdr, Some(t)) => {
                let payload = Owned::decode_cdr(t, self.bytes)?;
                Ok(serde_json::to_value(payload.as_msg())?)
            }
            (Encoding::Cdr, None) => Err(Refusal::NoPayload.into()),
            (Encoding::Refused(r), _) => Err(r.clone().into()),
        }
    }
}

/// A payload's ros2msg schema name (`tandem/msg/PlantState`) and text.
pub struct CdrSchema;

impl Visit for CdrSchema {
    type Out = (String, String);

    fn visit<T: Payload>(self, _: Topic<T>) -> Self::Out {
        let name = std::any::type_name::<T>()
            .rsplit("::")
            .next()
            .unwrap_or("Payload");
        (format!("tandem/msg/{name}"), cdr::schema::<T>())
    }
}

/// A message read with the `mcap` crate as JSON: as recorded, or its CDR payload's JSON
/// (for tests and tools that read a recording with that crate).
pub fn json_of(m: &mcap::Message<'_>) -> Result<serde_json::Value, DecodeError> {
    let topic = crate::topics::parse(&m.channel.topic).map(|(t, _)| t);
    let (name, schema) = m
        .channel
        .schema
        .as_ref()
        .map_or(("", &[][..]), |s| (s.name.as_str(), &s.data[..]));
    let encoding = Encoding::of_channel(topic, &m.channel.message_encoding, name, schema);
    Data {
        bytes: &m.data,
        encoding: &encoding,
    }
    .json(topic)
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use tandem_messages::topics::Msg;
    use tandem_messages::PlantState;

    use super::*;
    use crate::read::for_each_message;

    /// A file of one plant state in CDR, its channel's schema `schema`.
    fn file_with_schema(name: &str, schema: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("tandem-encoding-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{name}.mcap"));
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&path).unwrap(),
        ))
        .unwrap();
        let s = w
            .add_schema("tandem/msg/PlantState", "ros2msg", schema.as_bytes())
            .unwrap();
        let c = w
            .add_channel(s, crate::topics::STATE, "cdr", &BTreeMap::new())
            .unwrap();
        let mut state = PlantState::default();
        state.header.tick = 7;
        let mut buf = Vec::new();
        Msg::State(&state).encode_cdr(&mut buf);
        let header = mcap::records::MessageHeader {
            channel_id: c,
            sequence: 0,
            log_time: 7,
            publish_time: 7,
        };
        w.write_to_known_channel(&header, &buf).unwrap();
        w.finish().unwrap();
        path
    }

    #[test]
    fn a_payload_of_this_builds_schema_reads_and_another_schema_is_refused_by_name() {
        let ours = cdr::schema::<PlantState>();
        let path = file_with_schema("ours", &ours);
        let mut ticks = Vec::new();
        for_each_message(&path, |_, _, _, data| {
            ticks.push(data.decode::<PlantState>()?.header.tick);
            Ok(())
        })
        .unwrap();
        assert_eq!(ticks, [7]);

        let other = ours.replace("float64 time_s\n", "float32 time_s\n");
        let path = file_with_schema("other", &other);
        let e = for_each_message(&path, |_, _, _, data| {
            data.decode::<PlantState>().map(|_| ())
        })
        .unwrap_err();
        let text = format!("{e}: {}", std::error::Error::source(&e).unwrap());
        assert!(text.contains("/plant/state"), "{text}");
        assert!(
            text.contains("recorded as tandem/msg/PlantState with another layout"),
            "{text}"
        );
    }
}
