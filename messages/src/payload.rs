//! What every payload has: a header, a serialization with its JSON Schema, and checks of
//! its indexes against a run.

use schemars::JsonSchema;
use serde::Serialize;

use crate::cdr::Cdr;
use crate::fit::{header_fits, Fits, Misfit, Sizes};
use crate::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, Header, LoggerProgress, MissionPhase,
    PlantState, PlantTiming, ProcessEvent, ZeroCopySend,
};

/// Every payload carries a [`Header`]. It serializes, has a JSON Schema, and has a CDR
/// encoding with its ros2msg schema ([`crate::cdr`]): the recorder writes any payload with
/// its schema. Its indexes can be checked against a run ([`Fits`]).
pub trait Payload:
    ZeroCopySend + Copy + std::fmt::Debug + Serialize + JsonSchema + Fits + Cdr + 'static
{
    /// The payload's header.
    fn header(&self) -> &Header;
    /// The payload's header, to stamp before sending.
    fn header_mut(&mut self) -> &mut Header;
    /// The robot it is about, for payloads of one robot (a command, a request).
    fn robot(&self) -> Option<u32> {
        None
    }
    /// The controller it is about, for payloads of one controller (a status).
    fn controller(&self) -> Option<u32> {
        None
    }
}

macro_rules! payloads {
    ($($t:ty),*; robot: $($r:ty),*; controller: $($c:ty),*) => {
        $(
            impl Payload for $t {
                fn header(&self) -> &Header { &self.header }
                fn header_mut(&mut self) -> &mut Header { &mut self.header }
            }
        )*
        $(
            impl Payload for $r {
                fn header(&self) -> &Header { &self.header }
                fn header_mut(&mut self) -> &mut Header { &mut self.header }
                fn robot(&self) -> Option<u32> { Some(self.robot) }
            }
        )*
        $(
            impl Payload for $c {
                fn header(&self) -> &Header { &self.header }
                fn header_mut(&mut self) -> &mut Header { &mut self.header }
                fn controller(&self) -> Option<u32> { Some(self.controller) }
            }
        )*
    };
}

payloads!(
    PlantState,
    CoopVelocity,
    MissionPhase,
    ProcessEvent,
    PlantTiming,
    LoggerProgress;
    robot: Command,
    CoopRequest;
    controller: ControllerStatus
);

/// Ok when payload `v` (its indexes and its header) can be of a run of `sizes`, received
/// at `now_ns` of the wall clock.
pub fn payload_fits<T: Payload>(v: &T, sizes: &Sizes, now_ns: u64) -> Result<(), Misfit> {
    v.fits(sizes)?;
    header_fits(v.header(), sizes, now_ns)
}
