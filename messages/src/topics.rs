//! The topics of a run: the one table that says, for each, its id, service name, payload
//! type, recorded channel, whether replay compares it, who publishes it, who reads it and
//! whom a sample wakes.
//!
//! Everything else is derived from it: [`TopicId`] and [`TopicId::ALL`], the message
//! enums [`Msg`] and [`Owned`], the typed handles ([`Topic`], one constant per topic),
//! the bus's services, every process's inbox and outbox sets, the bridge's dispatch
//! ([`TopicId::visit`]), the ABI document, the logger's channels and the run's wake map
//! (`Topology`, which expands each [`Party`] to the run's roles).

use crate::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, Header, LoggerProgress, MissionPhase,
    Payload, PlantState, PlantTiming, ProcessEvent,
};

/// Who publishes, reads or is woken by a topic, before a run's roles are known.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Party {
    /// The plant.
    Plant,
    /// Every controller of the run.
    Controllers,
    /// The coordinator, where one runs (per-robot control).
    Coordinator,
    /// Whoever decides the phase: the coordinator, or else the one controller.
    PhaseOwner,
    /// The run's logger.
    Logger,
    /// The supervisor.
    Supervisor,
    /// Every supervised process of the run (then the supervisor, if named too).
    Processes,
}

/// How a topic is recorded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// One channel of this name.
    One(&'static str),
    /// One channel per robot: prefix, the robot's name.
    PerRobot(&'static str),
    /// One channel per controller: prefix, the controller's name, suffix.
    PerController(&'static str, &'static str),
    /// Not recorded (internal to the run's protocol).
    None,
}

impl Channel {
    /// The channel's name for the robot or controller `who` (ignored by [`Channel::One`]).
    pub fn name(&self, who: &str) -> Option<String> {
        match self {
            Channel::One(name) => Some((*name).to_string()),
            Channel::PerRobot(prefix) => Some(format!("{prefix}{who}")),
            Channel::PerController(prefix, suffix) => Some(format!("{prefix}{who}{suffix}")),
            Channel::None => None,
        }
    }

    /// The robot or controller a channel of this kind is of: the inverse of
    /// [`Channel::name`] (`""` for [`Channel::One`]; None: not a channel of this kind).
    pub fn who<'a>(&self, channel: &'a str) -> Option<&'a str> {
        match self {
            Channel::One(name) => (channel == *name).then_some(""),
            Channel::PerRobot(prefix) => channel.strip_prefix(prefix),
            Channel::PerController(prefix, suffix) => {
                channel.strip_prefix(prefix)?.strip_suffix(suffix)
            }
            Channel::None => None,
        }
    }
}

/// A row of the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    /// The topic.
    pub id: TopicId,
    /// The iceoryx2 service name (under the run's prefix).
    pub service: &'static str,
    /// The payload type's name (docs/ABI.md).
    pub payload: &'static str,
    /// What it carries, from whom to whom, in words (docs/ABI.md).
    pub flow: &'static str,
    /// How the logger records it.
    pub channel: Channel,
    /// Whether `tandem replay` recomputes and compares it: a computed output of the run
    /// (events and timing are measurements).
    pub replayed: bool,
    /// Who publishes it.
    pub from: &'static [Party],
    /// Who reads it (the supervisor aside: it reads what it follows, on every host).
    pub to: &'static [Party],
    /// Whom a publisher wakes after each sample.
    pub wakes: &'static [Party],
}

/// A publish-subscribe topic of payload `T`, typed: the bus opens ports with it, and it
/// converts between its payload and [`Msg`].
pub struct Topic<T: 'static> {
    /// The topic.
    pub id: TopicId,
    /// The iceoryx2 service name.
    pub name: &'static str,
    wrap: for<'a> fn(&'a T) -> Msg<'a>,
    unwrap: for<'a> fn(Msg<'a>) -> Option<&'a T>,
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Topic<T> {}

impl<T> Topic<T> {
    /// `value` as a message of this topic.
    pub fn msg<'a>(&self, value: &'a T) -> Msg<'a> {
        (self.wrap)(value)
    }

    /// The payload of `msg`, if it is a message of this topic.
    pub fn payload<'a>(&self, msg: Msg<'a>) -> Option<&'a T> {
        if msg.topic() == self.id {
            (self.unwrap)(msg)
        } else {
            None
        }
    }
}

/// Code run with a topic's type: [`TopicId::visit`] calls it with the typed handle, so a
/// value known at run time reaches generic code (ports of any payload).
pub trait Visit {
    /// What it gives back.
    type Out;
    /// Called with the topic's typed handle.
    fn visit<T: Payload>(self, topic: Topic<T>) -> Self::Out;
}

/// The table: `Id / MsgVariant: Payload = CONSTANT { ... }`.
macro_rules! topics {
    ($(
        $(#[doc = $doc:literal])*
        $id:ident / $msg:ident : $ty:ident = $konst:ident {
            service: $service:literal,
            flow: $flow:literal,
            channel: $channel:expr,
            replayed: $replayed:literal,
            from: [$($from:ident),*],
            to: [$($to:ident),*],
            wakes: [$($wakes:ident),*] $(,)?
        }
    ),* $(,)?) => {
        /// Every topic of a run, for code that handles them by value.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum TopicId {
            $($(#[doc = $doc])* $id),*
        }

        const INFO: &[TopicInfo] = &[$(TopicInfo {
            id: TopicId::$id,
            service: $service,
            payload: stringify!($ty),
            flow: $flow,
            channel: $channel,
            replayed: $replayed,
            from: &[$(Party::$from),*],
            to: &[$(Party::$to),*],
            wakes: &[$(Party::$wakes),*],
        }),*];

        impl TopicId {
            /// Every topic, in the table's order.
            pub const ALL: &'static [TopicId] = &[$(TopicId::$id),*];

            /// Calls `v` with this topic's typed handle.
            pub fn visit<V: Visit>(self, v: V) -> V::Out {
                match self {
                    $(TopicId::$id => v.visit($konst)),*
                }
            }
        }

        $(
            $(#[doc = $doc])*
            pub const $konst: Topic<$ty> = Topic {
                id: TopicId::$id,
                name: $service,
                wrap: |v| Msg::$msg(v),
                unwrap: |m| match m {
                    Msg::$msg(v) => Some(v),
                    _ => None,
                },
            };
        )*

        /// One message of a topic, borrowed from where it arrived (shared memory, a test).
        #[derive(Clone, Copy, Debug)]
        pub enum Msg<'a> {
            $($(#[doc = $doc])* $msg(&'a $ty)),*
        }

        impl Msg<'_> {
            /// The topic the message travels on.
            pub fn topic(&self) -> TopicId {
                match self {
                    $(Msg::$msg(_) => TopicId::$id),*
                }
            }

            /// The message's header.
            pub fn header(&self) -> &Header {
                match self {
                    $(Msg::$msg(m) => m.header()),*
                }
            }

            /// The robot it is about (a command, a request; see [`Payload::robot`]).
            pub fn robot(&self) -> Option<u32> {
                match self {
                    $(Msg::$msg(m) => m.robot()),*
                }
            }

            /// The controller it is about (a status; see [`Payload::controller`]).
            pub fn controller(&self) -> Option<u32> {
                match self {
                    $(Msg::$msg(m) => m.controller()),*
                }
            }

            /// Ok when its indexes fit a run of `sizes` (see [`crate::fit`]).
            pub fn fits(&self, sizes: &crate::Sizes) -> Result<(), crate::Misfit> {
                match self {
                    $(Msg::$msg(m) => crate::Fits::fits(*m, sizes)),*
                }
            }
        }

        impl Msg<'_> {
            /// The payload's CDR ([`crate::cdr`]) in `buf`.
            pub fn encode_cdr(&self, buf: &mut Vec<u8>) {
                match self {
                    $(Msg::$msg(m) => crate::cdr::encode(*m, buf)),*
                }
            }
        }

        impl Owned {
            /// The payload of `topic` in CDR `data`.
            pub fn decode_cdr(topic: TopicId, data: &[u8]) -> Result<Self, crate::cdr::CdrError> {
                Ok(match topic {
                    $(TopicId::$id => Owned::$msg(crate::cdr::decode(data)?)),*
                })
            }
        }

        /// A message serializes as its payload.
        impl serde::Serialize for Msg<'_> {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                match self {
                    $(Msg::$msg(m) => m.serialize(s)),*
                }
            }
        }

        /// An owned copy of a [`Msg`].
        // The variants are the payloads themselves (up to a few KiB): boxing them would
        // allocate per message.
        #[allow(clippy::large_enum_variant)]
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub enum Owned {
            $($(#[doc = $doc])* $msg($ty)),*
        }

        impl Owned {
            /// A copy of `msg`.
            pub fn of(msg: Msg<'_>) -> Self {
                match msg {
                    $(Msg::$msg(m) => Owned::$msg(*m)),*
                }
            }

            /// The message, borrowed.
            pub fn as_msg(&self) -> Msg<'_> {
                match self {
                    $(Owned::$msg(m) => Msg::$msg(m)),*
                }
            }

            /// The message's header, to stamp.
            pub fn header_mut(&mut self) -> &mut Header {
                match self {
                    $(Owned::$msg(m) => m.header_mut()),*
                }
            }
        }
    };
}

impl TopicId {
    /// Its row of the table.
    pub const fn info(self) -> &'static TopicInfo {
        &INFO[self as usize]
    }

    /// The service name.
    pub const fn name(self) -> &'static str {
        self.info().service
    }
}

impl Owned {
    /// The topic the message travels on.
    pub fn topic(&self) -> TopicId {
        self.as_msg().topic()
    }

    /// The payload, if this is a message of `topic`.
    pub fn payload<T>(&self, topic: Topic<T>) -> Option<&T> {
        topic.payload(self.as_msg())
    }
}

topics! {
    /// Plant state, once per tick (also its checkpoint).
    State / State: PlantState = PLANT_STATE {
        service: "tandem/plant/state",
        flow: "plant -> controllers, logger, supervisor",
        channel: Channel::One("/plant/state"),
        replayed: true,
        from: [Plant],
        // The coordinator at its start only.
        to: [Controllers, Coordinator, Logger],
        wakes: [Controllers],
    },
    /// Velocity commands.
    Command / Command: Command = COMMAND {
        service: "tandem/command",
        flow: "controllers -> plant",
        channel: Channel::PerRobot("/command/"),
        replayed: true,
        from: [Controllers],
        to: [Plant, Logger],
        wakes: [Plant],
    },
    /// First-pass results in cooperative actions.
    Request / Request: CoopRequest = COOP_REQUEST {
        service: "tandem/coop/request",
        flow: "controllers -> coordinator",
        channel: Channel::PerRobot("/coop/request/"),
        replayed: true,
        from: [Controllers],
        to: [Coordinator, Logger],
        wakes: [Coordinator],
    },
    /// Feasible cooperative velocities.
    Velocity / Velocity: CoopVelocity = COOP_VELOCITY {
        service: "tandem/coop/velocity",
        flow: "coordinator -> controllers",
        channel: Channel::One("/coop/velocity"),
        replayed: true,
        from: [Coordinator],
        to: [Controllers, Logger],
        wakes: [Controllers],
    },
    /// Mission phase of each tick.
    Phase / Phase: MissionPhase = PHASE {
        service: "tandem/mission/phase",
        flow: "phase owner (coordinator, or the central controller) -> all",
        channel: Channel::One("/mission/phase"),
        replayed: true,
        from: [PhaseOwner],
        to: [Controllers, Plant, Logger],
        wakes: [Controllers, Plant],
    },
    /// Task activations and errors.
    Status / Status: ControllerStatus = STATUS {
        service: "tandem/controller/status",
        flow: "controllers -> coordinator, logger, supervisor",
        channel: Channel::PerController("/controller/", "/status"),
        replayed: true,
        from: [Controllers],
        to: [Coordinator, Logger],
        wakes: [Coordinator],
    },
    /// Process and fault events (ready, heartbeats, faults, the plant's end).
    Events / Event: ProcessEvent = EVENTS {
        service: "tandem/events",
        flow: "any -> logger, supervisor",
        channel: Channel::One("/events"),
        replayed: false,
        from: [Processes, Supervisor],
        to: [Logger],
        wakes: [Supervisor],
    },
    /// The last state of a dead plant, for its restart to resume from.
    Restore / Restore: PlantState = RESTORE {
        service: "tandem/plant/restore",
        flow: "supervisor -> restarted plant (the dead plant's last state)",
        channel: Channel::None,
        replayed: false,
        from: [Supervisor],
        to: [Plant],
        wakes: [Plant],
    },
    /// Real-time timing statistics, at the end.
    Timing / Timing: PlantTiming = TIMING {
        service: "tandem/plant/timing",
        flow: "plant -> supervisor (real time, at the end)",
        channel: Channel::One("/plant/timing"),
        replayed: false,
        from: [Plant],
        to: [Logger],
        wakes: [],
    },
    /// How far the logger has recorded (lockstep pacing).
    Progress / Progress: LoggerProgress = LOGGER_PROGRESS {
        service: "tandem/logger/progress",
        flow: "logger -> plant (lockstep pacing)",
        channel: Channel::None,
        replayed: false,
        from: [Logger],
        to: [Plant],
        wakes: [Plant],
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_replay_compares_is_recorded_and_computed_by_a_process_of_the_tick() {
        for t in TopicId::ALL {
            let info = t.info();
            if info.replayed {
                assert_ne!(info.channel, Channel::None, "{t:?} is not recorded");
                assert!(!info.from.contains(&Party::Supervisor), "{t:?}");
            }
        }
        let replayed = TopicId::ALL.iter().filter(|t| t.info().replayed).count();
        assert_eq!(replayed, 6);
    }

    #[test]
    fn the_table_is_in_the_order_of_the_ids() {
        for (i, t) in TopicId::ALL.iter().enumerate() {
            assert_eq!(*t as usize, i);
            assert_eq!(t.info().id, *t);
        }
    }

    #[test]
    fn service_names_are_unique_and_under_tandem() {
        let mut names: Vec<&str> = TopicId::ALL.iter().map(|t| t.name()).collect();
        assert!(names.iter().all(|n| n.starts_with("tandem/")));
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), TopicId::ALL.len());
    }

    #[test]
    fn a_typed_handle_converts_its_own_messages_only() {
        let s = PlantState::default();
        let m = PLANT_STATE.msg(&s);
        assert_eq!(m.topic(), TopicId::State);
        assert!(PLANT_STATE.payload(m).is_some());
        // The same payload type on another topic is another topic's message.
        assert!(RESTORE.payload(m).is_none());
        assert!(RESTORE.payload(RESTORE.msg(&s)).is_some());
        assert_eq!(Owned::of(m).payload(PLANT_STATE), Some(&s));
    }

    #[test]
    fn channels_name_robots_and_controllers() {
        let name = |t: TopicId, who| t.info().channel.name(who);
        assert_eq!(name(TopicId::Command, "left").unwrap(), "/command/left");
        assert_eq!(
            name(TopicId::Status, "central").unwrap(),
            "/controller/central/status"
        );
        assert_eq!(name(TopicId::State, "").unwrap(), "/plant/state");
        assert_eq!(name(TopicId::Progress, ""), None);
        // And back.
        let who = |t: TopicId, channel| t.info().channel.who(channel);
        assert_eq!(who(TopicId::Command, "/command/left"), Some("left"));
        assert_eq!(
            who(TopicId::Status, "/controller/central/status"),
            Some("central")
        );
        assert_eq!(who(TopicId::Status, "/controller/central/x"), None);
        assert_eq!(who(TopicId::State, "/plant/state"), Some(""));
        assert_eq!(who(TopicId::State, "/plant/timing"), None);
        assert_eq!(who(TopicId::Progress, ""), None);
    }

    #[test]
    fn a_message_names_its_robot_or_controller() {
        let c = Command {
            robot: 1,
            ..Command::default()
        };
        assert_eq!(COMMAND.msg(&c).robot(), Some(1));
        assert_eq!(COMMAND.msg(&c).controller(), None);
        let s = ControllerStatus {
            controller: 2,
            ..ControllerStatus::default()
        };
        assert_eq!(STATUS.msg(&s).controller(), Some(2));
        assert_eq!(STATUS.msg(&s).robot(), None);
        assert_eq!(PLANT_STATE.msg(&PlantState::default()).robot(), None);
    }

    #[test]
    fn a_visit_reaches_the_typed_handle_of_each_topic() {
        struct Size;
        impl Visit for Size {
            type Out = (TopicId, usize);
            fn visit<T: Payload>(self, topic: Topic<T>) -> Self::Out {
                (topic.id, std::mem::size_of::<T>())
            }
        }
        for t in TopicId::ALL {
            assert_eq!(t.visit(Size).0, *t);
        }
        assert_eq!(
            TopicId::Restore.visit(Size).1,
            std::mem::size_of::<PlantState>()
        );
    }
}
