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

/// The bytes of `value` on the wire: its bytes in shared memory up to the last non-zero
/// one. A payload's unused capacity (robots past the mission's, a physics block the
/// kinematic plant leaves empty) is zeros at its end, and the link need not carry it.
pub fn encode<T: Payload>(value: &T) -> &[u8] {
    let all = bytes_of(value);
    let mut end = all.len();
    // Eight bytes at a time, then one: the zeros of a state's tail are thousands of bytes.
    while end >= 8 && all[end - 8..end] == [0; 8] {
        end -= 8;
    }
    while end > 0 && all[end - 1] == 0 {
        end -= 1;
    }
    &all[..end]
}

/// All `size_of::<T>()` bytes of `value`, as in shared memory.
fn bytes_of<T: Payload>(value: &T) -> &[u8] {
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

/// A payload from the bytes of [`encode`], its trailing zeros restored; None when there
/// are more bytes than the type has.
pub fn decode<T: Payload>(bytes: &[u8]) -> Option<T> {
    if bytes.len() > std::mem::size_of::<T>() {
        return None;
    }
    let mut value = std::mem::MaybeUninit::<T>::zeroed();
    // SAFETY: the length is checked, so the copy stays inside `value`; every payload is
    // plain data (integers, floats and arrays of them, no references, no enums, no
    // bools), for which every bit pattern, all zeros included, is a value.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), value.as_mut_ptr().cast::<u8>(), bytes.len());
        Some(value.assume_init())
    }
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
    fn a_sample_crosses_bit_for_bit_without_its_trailing_zeros_and_a_longer_one_is_refused() {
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
        // The empty physics block at the state's end does not cross, and is zeros again.
        assert!(
            bytes.len() <= std::mem::size_of::<PlantState>() - std::mem::size_of_val(&s.physics)
        );
        s.physics.store(1, &[2.5]).unwrap();
        let full = encode(&s).to_vec();
        assert!(full.len() > bytes.len());
        assert_eq!(decode::<PlantState>(&full), Some(s));
        // Nothing at all is the state of all zeros.
        let zeros: PlantState = decode(&[]).unwrap();
        assert!(encode(&zeros).is_empty());
        // An odd offset: the buffer need not be aligned.
        let mut shifted = vec![0u8];
        shifted.extend_from_slice(&full);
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
