//! The channels of a run's recording and live view, each with its schema: one per topic
//! (the payload in CDR with its ros2msg schema in a recording, in JSON with its JSON Schema
//! as the apps read it, `schema`, in the live view; events as `foxglove.Log`), then `/tf`
//! and `/scene`.

use tandem_messages::topics::{Topic, TopicId, Visit};
use tandem_messages::Payload;

use crate::encoding::CdrSchema;
use crate::foxglove::{FRAME_TRANSFORMS_SCHEMA, LOG_SCHEMA};
use crate::scene::SCENE_UPDATE_SCHEMA;
use crate::topics::{self, Names};

/// A channel with its schema: what the recording and the live view advertise.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelSchema {
    /// The channel (`/plant/state`).
    pub topic: String,
    /// The schema's name (`tandem.PlantState`, `foxglove.Log`).
    pub schema_name: String,
    /// The schema.
    pub schema: String,
    /// The schema's encoding (`ros2msg`, `jsonschema`).
    pub schema_encoding: &'static str,
    /// The messages' encoding (`cdr`, `json`).
    pub message_encoding: &'static str,
}

/// How the payloads' channels are encoded (`/tf`, `/scene` and the events are JSON).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Payloads {
    /// CDR (a recording).
    Cdr,
    /// JSON (the live view).
    Json,
}

/// Every channel of a run of `names`, in the table's order, then `/tf` and `/scene`.
pub fn channels(names: &Names, payloads: Payloads) -> serde_json::Result<Vec<ChannelSchema>> {
    let schema = |topic: &str, name: &str, schema: &str| ChannelSchema {
        topic: topic.to_string(),
        schema_name: name.to_string(),
        schema: schema.to_string(),
        schema_encoding: "jsonschema",
        message_encoding: "json",
    };
    let mut out = Vec::new();
    for (topic, channel) in names.channels() {
        if topic == TopicId::Events {
            out.push(schema(channel, "foxglove.Log", LOG_SCHEMA));
        } else if payloads == Payloads::Cdr {
            let (name, text) = topic.visit(CdrSchema);
            out.push(ChannelSchema {
                schema_encoding: "ros2msg",
                message_encoding: "cdr",
                ..schema(channel, &name, &text)
            });
        } else {
            let (name, json) = topic.visit(SchemaOf);
            out.push(schema(channel, &name, &json?));
        }
    }
    out.push(schema(
        topics::TF,
        "foxglove.FrameTransforms",
        FRAME_TRANSFORMS_SCHEMA,
    ));
    out.push(schema(
        topics::SCENE,
        "foxglove.SceneUpdate",
        SCENE_UPDATE_SCHEMA,
    ));
    Ok(out)
}

/// A payload's schema name (`tandem.PlantState`) and JSON Schema.
struct SchemaOf;

impl Visit for SchemaOf {
    type Out = (String, serde_json::Result<String>);

    fn visit<T: Payload>(self, _: Topic<T>) -> Self::Out {
        let name = std::any::type_name::<T>()
            .rsplit("::")
            .next()
            .unwrap_or("Payload");
        let schema = crate::schema::foxglove_schema::<T>();
        (format!("tandem.{name}"), serde_json::to_string(&schema))
    }
}
