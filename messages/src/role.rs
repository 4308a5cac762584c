//! Who a process of a run is: its role, written `plant`, `controller.<name>`, ... everywhere
//! (node names, wake services, events, the summary, `--inject`).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The role of a process in a run.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    /// Simulates the robots (or stands for the real ones).
    Plant,
    /// One controller: a robot's name, or `central` for the one controller of a central
    /// mission.
    Controller(String),
    /// Merges the arms' requests into feasible object velocities; owns the phase then.
    Coordinator,
    /// Records every topic.
    Logger,
    /// Launches, watches and restarts the others.
    Supervisor,
    /// Forwards the services that cross a host boundary (one per host of a deployment).
    Bridge,
    /// Anything else that joins a run to watch it (`tandem top`, a test).
    Observer(String),
}

impl Role {
    /// The controller of `name`.
    pub fn controller(name: impl Into<String>) -> Self {
        Role::Controller(name.into())
    }

    /// An observer named `name`.
    pub fn observer(name: impl Into<String>) -> Self {
        Role::Observer(name.into())
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Role::Plant => f.write_str("plant"),
            Role::Controller(n) => write!(f, "controller.{n}"),
            Role::Coordinator => f.write_str("coordinator"),
            Role::Logger => f.write_str("logger"),
            Role::Supervisor => f.write_str("supervisor"),
            Role::Bridge => f.write_str("bridge"),
            Role::Observer(n) => write!(f, "observer.{n}"),
        }
    }
}

/// A name that is no role.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "`{0}` is not a process role (plant, controller.NAME, coordinator, logger, supervisor, bridge, observer.NAME)"
)]
pub struct ParseRoleError(pub String);

impl FromStr for Role {
    type Err = ParseRoleError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let named = |rest: &str, f: fn(String) -> Role| {
            let ok = !rest.is_empty()
                && rest
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c));
            ok.then(|| f(rest.to_string()))
                .ok_or_else(|| ParseRoleError(s.to_string()))
        };
        match s {
            "plant" => Ok(Role::Plant),
            "coordinator" => Ok(Role::Coordinator),
            "logger" => Ok(Role::Logger),
            "supervisor" => Ok(Role::Supervisor),
            "bridge" => Ok(Role::Bridge),
            _ => match s.split_once('.') {
                Some(("controller", rest)) => named(rest, Role::Controller),
                Some(("observer", rest)) => named(rest, Role::Observer),
                _ => Err(ParseRoleError(s.to_string())),
            },
        }
    }
}

impl Serialize for Role {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Role {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_role_round_trips_through_its_name() {
        for r in [
            Role::Plant,
            Role::controller("left"),
            Role::controller("central"),
            Role::Coordinator,
            Role::Logger,
            Role::Supervisor,
            Role::Bridge,
            Role::observer("top.42"),
        ] {
            assert_eq!(r.to_string().parse::<Role>(), Ok(r));
        }
        assert_eq!(Role::controller("left").to_string(), "controller.left");
    }

    #[test]
    fn names_that_are_no_role_are_refused() {
        for bad in [
            "",
            "plant2",
            "controller.",
            "controller",
            "ctl.left",
            "observer.a b",
        ] {
            assert!(bad.parse::<Role>().is_err(), "{bad}");
        }
    }
}
