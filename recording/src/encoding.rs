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
    /// CDR with another schema than this build's: another version of the payload, which
    /// this build does not read.
    OtherCdr {
        /// The recorded schema's name.
        schema: String,
    },
    /// An encoding this build does not read.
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
        match message_encoding {
            "json" => Encoding::Json,
            "cdr" if topic.is_some_and(|t| t.visit(CdrSchema).1.as_bytes() == schema) => {
                Encoding::Cdr
            }
            "cdr" => Encoding::OtherCdr {
                schema: schema_name.to_string(),
            },
            other => Encoding::Unknown(other.to_string()),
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
    /// The payload of another version of tandem.
    #[error(
        "recorded as {schema} with another layout than this build's (another version of \
         tandem wrote it; that version reads it)"
    )]
    OtherLayout {
        /// The recorded schema's name.
        schema: String,
    },
    /// An encoding this build does not read.
    #[error("message encoding `{0}`: this build reads `cdr` and `json`")]
    Unknown(String),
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
            e => Err(e.error()),
        }
    }

    /// The payload of `topic` if the message is CDR (None: JSON, which a caller reads
    /// with [`Self::decode`] or as it is).
    pub fn cdr_payload(&self, topic: TopicId) -> Result<Option<Owned>, DecodeError> {
        match self.encoding {
            Encoding::Cdr => Ok(Some(Owned::decode_cdr(topic, self.bytes)?)),
            Encoding::Json => Ok(None),
            e => Err(e.error()),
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
            (Encoding::Cdr, None) => Err(DecodeError::Unknown("cdr of no payload".into())),
            (e, _) => Err(e.error()),
        }
    }
}

impl Encoding {
    fn error(&self) -> DecodeError {
        match self {
            Encoding::OtherCdr { schema } => DecodeError::OtherLayout {
                schema: schema.clone(),
            },
            Encoding::Unknown(e) => DecodeError::Unknown(e.clone()),
            Encoding::Json | Encoding::Cdr => unreachable!("a readable encoding"),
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
