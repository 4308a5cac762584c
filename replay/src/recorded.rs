//! A recording's messages as replay reads them: the payloads it compares, parsed from
//! their JSON, and where the recording is cut or damaged.

use std::path::PathBuf;

use serde::Serialize;
use tandem_messages::topics::{
    Msg, TopicId, COMMAND, COOP_REQUEST, COOP_VELOCITY, PHASE, PLANT_STATE, STATUS,
};
use tandem_messages::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, Header, MissionPhase, Payload, PlantState,
};
use tandem_recording::encoding::{Data, DecodeError};
use tandem_recording::topics;

pub use crate::senders::replays;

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

/// The topic of a recorded `channel`, if replay reads it.
pub fn topic_of(channel: &str) -> Option<TopicId> {
    topics::parse(channel)
        .map(|(t, _)| t)
        .filter(|t| replays(*t))
}

/// One parsed payload (the large ones boxed: a message moves through a channel and a
/// window by pointer).
#[derive(Clone, Debug, PartialEq)]
pub enum Parsed {
    /// `/plant/state`.
    State(Box<PlantState>),
    /// `/mission/phase`.
    Phase(MissionPhase),
    /// `/coop/velocity`.
    Velocity(Box<CoopVelocity>),
    /// `/command/<robot>`.
    Command(Command),
    /// `/coop/request/<robot>`.
    Request(Box<CoopRequest>),
    /// `/controller/<name>/status`.
    Status(Box<ControllerStatus>),
}

impl Parsed {
    /// The payload of `topic` in `data` (None: a topic replay does not read).
    pub fn of(topic: TopicId, data: Data<'_>) -> Result<Option<Self>, DecodeError> {
        Ok(Some(match topic {
            TopicId::State => Parsed::State(Box::new(data.decode()?)),
            TopicId::Phase => Parsed::Phase(data.decode()?),
            TopicId::Velocity => Parsed::Velocity(Box::new(data.decode()?)),
            TopicId::Command => Parsed::Command(data.decode()?),
            TopicId::Request => Parsed::Request(Box::new(data.decode()?)),
            TopicId::Status => Parsed::Status(Box::new(data.decode()?)),
            _ => return Ok(None),
        }))
    }

    /// A boxed copy of `msg` (None: a payload replay does not compare).
    pub fn of_msg(msg: Msg<'_>) -> Option<Self> {
        Some(match msg {
            Msg::State(m) => Parsed::State(Box::new(*m)),
            Msg::Phase(m) => Parsed::Phase(*m),
            Msg::Velocity(m) => Parsed::Velocity(Box::new(*m)),
            Msg::Command(m) => Parsed::Command(*m),
            Msg::Request(m) => Parsed::Request(Box::new(*m)),
            Msg::Status(m) => Parsed::Status(Box::new(*m)),
            _ => return None,
        })
    }

    /// The message, borrowed.
    pub fn msg(&self) -> Msg<'_> {
        match self {
            Parsed::State(m) => PLANT_STATE.msg(m),
            Parsed::Phase(m) => PHASE.msg(m),
            Parsed::Velocity(m) => COOP_VELOCITY.msg(m),
            Parsed::Command(m) => COMMAND.msg(m),
            Parsed::Request(m) => COOP_REQUEST.msg(m),
            Parsed::Status(m) => STATUS.msg(m),
        }
    }

    /// Its header.
    pub fn header(&self) -> &Header {
        match self {
            Parsed::State(m) => m.header(),
            Parsed::Phase(m) => m.header(),
            Parsed::Velocity(m) => m.header(),
            Parsed::Command(m) => m.header(),
            Parsed::Request(m) => m.header(),
            Parsed::Status(m) => m.header(),
        }
    }
}
