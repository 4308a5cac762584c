//! The recording as the second pass holds it: the messages of a window of ticks, each
//! tick's in recording order with repeats dropped, and the lookups the drivers make in
//! it (the newest life's state of a tick, the answers of a tick, ...). A tick leaves the
//! window once no driver can ask for it again, so memory does not grow with the
//! recording.

use std::collections::BTreeMap;

use tandem_messages::{
    Command, ControllerStatus, CoopRequest, CoopVelocity, Header, MissionPhase, Payload, PlantState,
};

use crate::recorded::Parsed;

/// One tick's messages: (channel index, message), in recording order.
#[derive(Debug, Default)]
pub struct Tick {
    msgs: Vec<(usize, Parsed)>,
}

/// The payloads of one type in a tick, in recording order.
macro_rules! of_type {
    ($name:ident, $variant:ident, $ty:ty) => {
        /// This tick's messages of the type, in recording order.
        pub fn $name(&self) -> impl Iterator<Item = &$ty> + '_ {
            self.msgs.iter().filter_map(|(_, m)| match m {
                Parsed::$variant(x) => Some(std::borrow::Borrow::<$ty>::borrow(x)),
                _ => None,
            })
        }
    };
}

impl Tick {
    of_type!(states, State, PlantState);
    of_type!(commands, Command, Command);
    of_type!(requests, Request, CoopRequest);
    of_type!(velocities, Velocity, CoopVelocity);
    of_type!(phases, Phase, MissionPhase);
    of_type!(statuses, Status, ControllerStatus);

    /// Every message, in recording order.
    pub fn messages(&self) -> impl Iterator<Item = &Parsed> + '_ {
        self.msgs.iter().map(|(_, m)| m)
    }
}

/// The newest (highest epoch; the later recorded on a tie) of `v`.
fn newest<'a, T: Payload>(v: impl Iterator<Item = &'a T>) -> Option<&'a T> {
    v.fold(None, |best: Option<&T>, m| match best {
        Some(b) if b.header().epoch > m.header().epoch => Some(b),
        _ => Some(m),
    })
}

/// The ticks held, by tick.
#[derive(Debug, Default)]
pub struct Window {
    ticks: BTreeMap<u64, Tick>,
    /// The most ticks held at once.
    pub most: usize,
}

impl Window {
    /// Takes one message read on `channel`; false when it repeats one held (same channel,
    /// epoch and seq: a restarted logger's history).
    pub fn insert(&mut self, channel: usize, m: Parsed) -> bool {
        let h = *m.header();
        let tick = self.ticks.entry(h.tick).or_default();
        let seen = tick.msgs.iter().any(|(c, x)| {
            let x = x.header();
            *c == channel && x.epoch == h.epoch && x.seq == h.seq
        });
        if seen {
            return false;
        }
        tick.msgs.push((channel, m));
        self.most = self.most.max(self.ticks.len());
        true
    }

    /// The messages of tick `k`, if any is held.
    pub fn tick(&self, k: u64) -> Option<&Tick> {
        self.ticks.get(&k)
    }

    /// The ticks held after `k`, oldest first.
    pub fn after(&self, k: Option<u64>) -> impl Iterator<Item = u64> + '_ {
        let from = k.map_or(std::ops::Bound::Unbounded, std::ops::Bound::Excluded);
        self.ticks
            .range((from, std::ops::Bound::Unbounded))
            .map(|(&t, _)| t)
    }

    /// Drops the ticks before `k`.
    pub fn forget_before(&mut self, k: u64) {
        self.ticks = self.ticks.split_off(&k);
    }

    /// The plant state of tick `k` (of the newest plant life that has it).
    pub fn state(&self, k: u64) -> Option<&PlantState> {
        newest(self.tick(k)?.states())
    }

    /// The phase owner's phase stamped `k` (its newest life's).
    pub fn phase(&self, k: u64) -> Option<&MissionPhase> {
        newest(self.tick(k)?.phases())
    }

    /// The phase message sent with `header`'s tick, epoch and seq (the very one a plant
    /// state carries as the phase it followed).
    pub fn phase_message(&self, header: &Header) -> Option<&MissionPhase> {
        self.tick(header.tick)?
            .phases()
            .filter(|p| p.header.epoch == header.epoch && p.header.seq == header.seq)
            .last()
    }

    /// Robot `robot`'s request of tick `k`.
    pub fn request(&self, robot: u32, k: u64) -> Option<&CoopRequest> {
        newest(self.tick(k)?.requests().filter(|r| r.robot == robot))
    }

    /// Controller `controller`'s status of tick `k`.
    pub fn status(&self, controller: u32, k: u64) -> Option<&ControllerStatus> {
        newest(
            self.tick(k)?
                .statuses()
                .filter(|s| s.controller == controller),
        )
    }

    /// Every recorded command of robot `robot` stamped `k`, in recording order.
    pub fn commands(&self, robot: u32, k: u64) -> impl Iterator<Item = &Command> + '_ {
        self.tick(k)
            .into_iter()
            .flat_map(Tick::commands)
            .filter(move |c| c.robot == robot)
    }

    /// Every recorded velocity stamped `k`, in recording order.
    pub fn velocities(&self, k: u64) -> impl Iterator<Item = &CoopVelocity> + '_ {
        self.tick(k).into_iter().flat_map(Tick::velocities)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_testkit::WithHeader;

    fn state(tick: u64, epoch: u64, seq: u64) -> Parsed {
        let s = PlantState {
            header: Header {
                tick,
                seq,
                epoch,
                stamp_ns: 0,
            },
            ..PlantState::default()
        };
        Parsed::State(Box::new(s))
    }

    #[test]
    fn a_repeat_is_dropped_and_the_newest_life_answers_a_lookup() {
        let mut w = Window::default();
        assert!(w.insert(0, state(4, 1, 4)));
        assert!(!w.insert(0, state(4, 1, 4)), "the same message again");
        assert!(w.insert(0, state(4, 2, 0)), "a restarted plant's");
        assert_eq!(w.state(4).unwrap().header.epoch, 2);
        let c = tandem_testkit::command(1, 4, 0.5).with_epoch(3);
        assert!(w.insert(1, Parsed::Command(c)));
        assert_eq!(w.commands(1, 4).count(), 1);
        assert_eq!(w.commands(0, 4).count(), 0);
        assert!(w.state(5).is_none());
        assert!(w.insert(0, state(6, 2, 2)));
        assert_eq!(w.after(Some(4)).collect::<Vec<_>>(), [6]);
        w.forget_before(5);
        assert!(w.state(4).is_none());
        assert_eq!((w.after(None).next(), w.most), (Some(6), 2));
    }
}
