//! What goes on the wire: one Zenoh key per (deployment, sending host, topic), and each
//! sample's bytes exactly as in shared memory (the `#[repr(C)]` layout of docs/ABI.md,
//! header included: receivers drop duplicates by its epoch and sequence number).

use tandem_bus::TopicId;
use tandem_messages::{EventKind, Payload, ProcessEvent};

/// The key `host`'s bridge publishes `topic` on: `tandem/<deploy>/data/<host>/<topic>`
/// (the topic's service name without its `tandem/`).
pub fn key(deploy: &str, host: &str, topic: TopicId) -> String {
    let name = topic.name();
    let name = name.strip_prefix("tandem/").unwrap_or(name);
    format!("tandem/{deploy}/data/{host}/{name}")
}

/// The key expression of everything `host`'s bridge publishes.
pub fn from_host(deploy: &str, host: &str) -> String {
    format!("tandem/{deploy}/data/{host}/**")
}

/// The liveliness token of `host`'s bridge: its peers send their recent samples again
/// when it appears (a restarted bridge, a link that is back).
pub fn alive(deploy: &str, host: &str) -> String {
    format!("tandem/{deploy}/alive/{host}")
}

/// The host a liveliness token of [`alive`] names.
pub fn alive_host<'a>(deploy: &str, key: &'a str) -> Option<&'a str> {
    key.strip_prefix("tandem/")?
        .strip_prefix(deploy)?
        .strip_prefix("/alive/")
}

/// The topic of a key of [`key`] sent from `host`.
pub fn topic_of(deploy: &str, host: &str, key: &str) -> Option<TopicId> {
    let prefix = format!("tandem/{deploy}/data/{host}/");
    let rest = key.strip_prefix(&prefix)?;
    TopicId::ALL
        .iter()
        .copied()
        .find(|t| t.name().strip_prefix("tandem/") == Some(rest))
}

/// The bytes of `value` as they are in shared memory.
pub fn encode<T: Payload>(value: &T) -> &[u8] {
    // SAFETY: every payload is `#[repr(C)]` plain data whose padding is spelled out as
    // zeroed `_pad` fields (docs/ABI.md), so all `size_of::<T>()` bytes are initialized;
    // the slice borrows `value` and lives no longer.
    unsafe {
        std::slice::from_raw_parts(
            std::ptr::from_ref(value).cast::<u8>(),
            std::mem::size_of::<T>(),
        )
    }
}

/// A payload from the bytes of [`encode`]; None when the length is not the type's.
pub fn decode<T: Payload>(bytes: &[u8]) -> Option<T> {
    if bytes.len() != std::mem::size_of::<T>() {
        return None;
    }
    // SAFETY: the length is checked; every payload is plain data (integers, floats and
    // arrays of them, no references, no enums, no bools), for which every bit pattern is
    // a value; `read_unaligned` copes with the buffer's alignment.
    Some(unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) })
}

/// Whether an event crosses the boundary: all but heartbeats, which only the sender's own
/// supervisor watches.
pub fn crosses(event: &ProcessEvent) -> bool {
    !event.is(EventKind::Heartbeat)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::{Command, PlantState};

    #[test]
    fn keys_name_the_deployment_the_sending_host_and_the_topic() {
        assert_eq!(
            key("two_hosts", "right", TopicId::Command),
            "tandem/two_hosts/data/right/command"
        );
        for &t in TopicId::ALL {
            let k = key("d", "base", t);
            assert_eq!(topic_of("d", "base", &k), Some(t), "{k}");
            assert_eq!(topic_of("d", "right", &k), None);
            assert_eq!(topic_of("e", "base", &k), None);
        }
        assert_eq!(alive_host("d", &alive("d", "right")), Some("right"));
        assert_eq!(alive_host("e", &alive("d", "right")), None);
    }

    #[test]
    fn a_sample_crosses_bit_for_bit_and_a_wrong_length_is_refused() {
        let mut s = PlantState::default();
        s.header.tick = 7;
        s.header.epoch = 99;
        s.robots[1].q[3] = -0.1234567890123;
        s.max_stress_position_m = f64::MIN_POSITIVE;
        let bytes = encode(&s).to_vec();
        let back: PlantState = decode(&bytes).unwrap();
        assert_eq!(encode(&back), &bytes[..]);
        assert_eq!(back, s);
        assert!(decode::<Command>(&bytes).is_none());
        // An odd offset: the buffer need not be aligned.
        let mut shifted = vec![0u8];
        shifted.extend_from_slice(&bytes);
        assert_eq!(decode::<PlantState>(&shifted[1..]), Some(s));
    }

    #[test]
    fn heartbeats_stay_on_their_host() {
        let beat = ProcessEvent::new(EventKind::Heartbeat, "controller.right", "");
        let end = ProcessEvent::new(EventKind::Shutdown, "plant", "tick 10");
        assert!(!crosses(&beat));
        assert!(crosses(&end));
    }
}
