//! How often each channel of the live view may send: a bound per kind of channel, one
//! [`Throttle`] per channel, the counts of what was held back.

use tandem_messages::topics::TopicId;
use tandem_recording::throttle::Throttle;

/// How a channel is bounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rate {
    /// At most this many messages per second.
    AtMost(f64),
    /// Every message (events: each one matters).
    Every,
    /// Only when it differs from the last one sent (the mission phase), and at least once
    /// a second for a client that joins late.
    OnChange,
}

/// The bounds of the view's channels: state, commands, cooperation, statuses at `rate`
/// (100 Hz by default), `/tf` at most 30 Hz (and never above `rate`), events all, the
/// phase on change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rates {
    /// The bound of the data channels (Hz).
    pub rate: f64,
}

/// The 3D panel draws at most at a screen's rate: `/tf` needs no more.
pub const TF_HZ: f64 = 30.0;

/// How often a late client gets the scene and the phase again (Hz).
pub const REPEAT_HZ: f64 = 1.0;

impl Default for Rates {
    fn default() -> Self {
        Self { rate: 100.0 }
    }
}

impl Rates {
    /// The bound of `topic`'s channels.
    pub fn of(&self, topic: TopicId) -> Rate {
        match topic {
            TopicId::Events => Rate::Every,
            TopicId::Phase => Rate::OnChange,
            _ => Rate::AtMost(self.rate),
        }
    }

    /// The bound of `/tf`.
    pub fn tf(&self) -> f64 {
        self.rate.min(TF_HZ)
    }

    /// A throttle for `rate` (the phase's: its repeat).
    pub fn throttle(rate: Rate) -> Throttle {
        match rate {
            Rate::AtMost(hz) => Throttle::at_most(Some(hz)),
            Rate::Every => Throttle::at_most(None),
            Rate::OnChange => Throttle::at_most(Some(REPEAT_HZ)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_all_phase_on_change_the_rest_bounded_and_tf_at_most_thirty() {
        let r = Rates::default();
        assert_eq!(r.of(TopicId::Events), Rate::Every);
        assert_eq!(r.of(TopicId::Phase), Rate::OnChange);
        assert_eq!(r.of(TopicId::State), Rate::AtMost(100.0));
        assert_eq!(r.of(TopicId::Command), Rate::AtMost(100.0));
        assert_eq!(r.tf(), 30.0);
        assert_eq!(Rates { rate: 10.0 }.tf(), 10.0);
    }
}
