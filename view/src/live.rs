//! [`LiveView`]: a Foxglove WebSocket server with the recording's channels, fed one
//! message at a time and bounded per channel by [`Rates`].

use std::collections::BTreeMap;
use std::sync::Arc;

use foxglove::websocket::Capability;
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use serde::Serialize;
use tandem_messages::topics::{Msg, TopicId, PHASE};
use tandem_messages::MissionPhase;
use tandem_missions::Mission;
use tandem_recording::channels::Payloads;
use tandem_recording::encoding::{Data, DecodeError};
use tandem_recording::foxglove::{self as fox, Frames, Shown};
use tandem_recording::throttle::Throttle;
use tandem_recording::topics::{self, Names};

use crate::assets::Assets;
use crate::rates::{Rate, Rates, REPEAT_HZ};

/// Why the view could not start or send.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The server did not start (the address is taken, or not one to bind).
    #[error("serving on {addr}: {source}")]
    Bind {
        /// `host:port` asked for.
        addr: String,
        /// Foxglove's error.
        #[source]
        source: foxglove::FoxgloveError,
    },
    /// A channel could not be made.
    #[error("advertising {topic}: {source}")]
    Channel {
        /// The channel.
        topic: String,
        /// Foxglove's error.
        #[source]
        source: foxglove::FoxgloveError,
    },
    /// A schema or a message did not encode.
    #[error("encoding a message as JSON")]
    Json(#[from] serde_json::Error),
    /// A recorded message did not decode.
    #[error("decoding a recorded message")]
    Decode(#[from] DecodeError),
}

/// One advertised channel and its bound.
struct Channel {
    raw: Arc<RawChannel>,
    rate: Rate,
    throttle: Throttle,
    /// The last message's JSON: its allocation is reused by the next.
    buf: Vec<u8>,
}

impl Channel {
    /// Whether a message at wall time `now_ns` goes out: someone listens, and the bound
    /// lets it through (held back ones are counted only while someone listens).
    fn due(&mut self, now_ns: u64) -> bool {
        self.raw.has_sinks() && self.throttle.admit(now_ns)
    }

    fn send(&mut self, log_ns: u64, value: &impl Serialize) -> Result<(), ViewError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value)?;
        self.raw
            .log_with_meta(&self.buf, PartialMetadata::with_log_time(log_ns));
        Ok(())
    }
}

/// The live view of one run.
pub struct LiveView {
    server: foxglove::WebSocketServerHandle,
    /// The channels' and the server's context: kept, or the channels have no sink.
    _context: Arc<Context>,
    /// Shared so that a message's channel borrows it while the channels change.
    names: Arc<Names>,
    channels: BTreeMap<String, Channel>,
    frames: Frames,
    scene: serde_json::Value,
    dt: f64,
    /// The last phase sent, its header left out (sent again only when it changes).
    phase: Option<MissionPhase>,
}

impl LiveView {
    /// Serves `mission`'s run on `host:port` (port 0: any free one) at `rates`.
    pub fn start(
        mission: &Mission,
        host: &str,
        port: u16,
        rates: Rates,
    ) -> Result<Self, ViewError> {
        let ctx = Context::new();
        let names = Names::of(mission);
        let mut channels = BTreeMap::new();
        for c in tandem_recording::channels::channels(&names, Payloads::Json)? {
            let schema = Schema::new(c.schema_name.clone(), "jsonschema", c.schema.into_bytes());
            let raw = ChannelBuilder::new(c.topic.clone())
                .message_encoding("json")
                .schema(schema)
                .context(&ctx)
                .build_raw()
                .map_err(|source| ViewError::Channel {
                    topic: c.topic.clone(),
                    source,
                })?;
            let rate = match c.topic.as_str() {
                topics::TF => Rate::AtMost(rates.tf()),
                topics::SCENE => Rate::AtMost(REPEAT_HZ),
                t => names.topic(t).map_or(Rate::Every, |t| rates.of(t)),
            };
            let throttle = Rates::throttle(rate);
            channels.insert(
                c.topic,
                Channel {
                    raw,
                    rate,
                    throttle,
                    buf: Vec::new(),
                },
            );
        }
        let assets = Assets::of(mission);
        let server = WebSocketServer::new()
            .name(format!("tandem {}", mission.name))
            .bind(host, port)
            .context(&ctx)
            .capabilities([Capability::Time])
            .fetch_asset_handler_blocking_fn(move |_client, uri: String| assets.fetch(&uri))
            .start_blocking()
            .map_err(|source| ViewError::Bind {
                addr: format!("{host}:{port}"),
                source,
            })?;
        let frames = Frames::of(mission);
        let scene = tandem_recording::scene::scene(mission, &frames);
        Ok(Self {
            server,
            _context: ctx,
            names: Arc::new(names),
            channels,
            frames,
            scene,
            dt: mission.dt,
            phase: None,
        })
    }

    /// The port it serves on.
    pub fn port(&self) -> u16 {
        self.server.port()
    }

    /// Sends what `msg` shows, as far as the bounds allow at wall time `now_ns`.
    pub fn publish(&mut self, msg: Msg<'_>, now_ns: u64) -> Result<(), ViewError> {
        let names = Arc::clone(&self.names);
        let Some(channel) = names.channel(msg) else {
            return Ok(());
        };
        let tick = msg.header().tick;
        let log_ns = (tick as f64 * self.dt * 1e9).round() as u64;
        if let Some(p) = PHASE.payload(msg) {
            return self.phase(channel, p, log_ns, now_ns);
        }
        let ch = self
            .channels
            .get_mut(channel)
            .expect("every channel is advertised");
        match fox::shown(msg) {
            Shown::State(s) => {
                if ch.due(now_ns) {
                    ch.send(log_ns, s)?;
                }
                let tf = self.channels.get_mut(topics::TF).expect("the /tf channel");
                if tf.due(now_ns) {
                    tf.send(log_ns, &self.frames.transforms(log_ns, s))?;
                    self.server.broadcast_time(log_ns);
                }
                self.repeat_scene(log_ns, now_ns)?;
            }
            Shown::Event(e) => {
                if ch.due(now_ns) {
                    ch.send(log_ns, &fox::log(log_ns, e))?;
                }
            }
            Shown::Plain => {
                if ch.due(now_ns) {
                    ch.send(log_ns, &msg)?;
                }
            }
        }
        Ok(())
    }

    /// The phase when it changed, and again at most once a second for late clients.
    fn phase(
        &mut self,
        channel: &str,
        p: &MissionPhase,
        log_ns: u64,
        now_ns: u64,
    ) -> Result<(), ViewError> {
        let plain = MissionPhase {
            header: Default::default(),
            ..*p
        };
        let ch = self.channels.get_mut(channel).expect("the phase channel");
        let changed = self.phase != Some(plain);
        let repeat = ch.due(now_ns);
        if ch.raw.has_sinks() && (changed || repeat) {
            ch.send(log_ns, &PHASE.msg(p))?;
            self.phase = Some(plain);
        }
        Ok(())
    }

    /// Sends a recorded message (`data`) on `channel`, as far as the bounds allow at wall
    /// time `now_ns`: the playback of a finished run. A payload in CDR is sent as its
    /// JSON (the live view's encoding); JSON as it was recorded.
    pub fn publish_recorded(
        &mut self,
        channel: &str,
        log_ns: u64,
        data: Data<'_>,
        now_ns: u64,
    ) -> Result<(), ViewError> {
        let topic = self.names.topic(channel);
        if topic == Some(TopicId::Phase) {
            let p: MissionPhase = data.decode()?;
            return self.phase(channel, &p, log_ns, now_ns);
        }
        let payload = match topic {
            Some(t) => data.cdr_payload(t)?,
            None => None,
        };
        let Some(ch) = self.channels.get_mut(channel) else {
            return Ok(());
        };
        if ch.due(now_ns) {
            match &payload {
                Some(p) => ch.send(log_ns, &p.as_msg())?,
                None => ch
                    .raw
                    .log_with_meta(data.bytes, PartialMetadata::with_log_time(log_ns)),
            }
        }
        if channel == topics::STATE {
            self.server.broadcast_time(log_ns);
            // The recording holds its scene once: a client that joins later gets it too.
            self.repeat_scene(log_ns, now_ns)?;
        }
        Ok(())
    }

    /// The scene again, at most once a second while someone listens: a client that joins
    /// late gets it.
    fn repeat_scene(&mut self, log_ns: u64, now_ns: u64) -> Result<(), ViewError> {
        let scene = self
            .channels
            .get_mut(topics::SCENE)
            .expect("the /scene channel");
        if scene.due(now_ns) {
            scene.send(log_ns, &self.scene)?;
        }
        Ok(())
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.client_count()
    }

    /// What each bounded channel held back while someone listened, by channel.
    pub fn dropped(&self) -> Vec<(&str, u64)> {
        self.channels
            .iter()
            .filter(|(_, c)| !matches!(c.rate, Rate::Every))
            .map(|(t, c)| (t.as_str(), c.throttle.dropped()))
            .collect()
    }

    /// Stops serving: clients are disconnected.
    pub fn stop(self) {
        let _ = self.server.stop();
    }
}
