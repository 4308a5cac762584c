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

/// The sending host and the topic of a key of [`key`]. No allocation: it runs per sample.
pub fn host_and_topic<'a>(deploy: &str, key: &'a str) -> Option<(&'a str, TopicId)> {
    let rest = key
        .strip_prefix("tandem/")?
        .strip_prefix(deploy)?
        .strip_prefix("/data/")?;
    let (host, name) = rest.split_once('/')?;
    let topic = TopicId::ALL
        .iter()
        .copied()
        .find(|t| t.name().strip_prefix("tandem/") == Some(name))?;
    Some((host, topic))
}

/// A run of the wire format: this many zero words (8 bytes each), then this many words
/// as they are. Payloads are at most a few KiB, far below 65,535 words.
const RUN_HEADER: usize = 4;

/// The bytes of `value` on the wire: its words in shared memory with every run of zero
/// words left out. A payload has room for 16 robots and a mission uses a few: the unused
/// entries (and a physics block the kinematic plant leaves empty) are zeros, in the
/// middle of the payload as at its end, and the link need not carry them. `out` is
/// reused: no allocation once it has grown to the largest payload.
pub fn encode_into<T: Payload>(value: &T, out: &mut Vec<u8>) {
    out.clear();
    let mut zeros: u16 = 0;
    // Where the open run's literal count is.
    let mut open: Option<usize> = None;
    // Every payload is 8-aligned, so its size is whole words.
    for w in bytes_of(value).chunks_exact(8) {
        if w == [0; 8] {
            open = None;
            zeros += 1;
            continue;
        }
        let at = *open.get_or_insert_with(|| {
            out.extend_from_slice(&zeros.to_le_bytes());
            out.extend_from_slice(&[0, 0]);
            zeros = 0;
            out.len() - 2
        });
        let n = u16::from_le_bytes([out[at], out[at + 1]]) + 1;
        out[at..at + 2].copy_from_slice(&n.to_le_bytes());
        out.extend_from_slice(w);
    }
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

/// A payload from the bytes of [`encode_into`], its zeros restored; None when the bytes
/// are not such an encoding of a `T` (a run past the type's end, a cut run).
pub fn decode<T: Payload>(bytes: &[u8]) -> Option<T> {
    let mut value = std::mem::MaybeUninit::<T>::zeroed();
    let size = std::mem::size_of::<T>();
    let (mut at, mut rest) = (0usize, bytes);
    while !rest.is_empty() {
        let head = rest.get(..RUN_HEADER)?;
        let zeros = usize::from(u16::from_le_bytes([head[0], head[1]])) * 8;
        let literal = usize::from(u16::from_le_bytes([head[2], head[3]])) * 8;
        let words = rest.get(RUN_HEADER..RUN_HEADER + literal)?;
        at += zeros;
        if at + literal > size {
            return None;
        }
        // SAFETY: `at + literal <= size` is checked, so the copy stays inside `value`.
        unsafe {
            let dst = value.as_mut_ptr().cast::<u8>().add(at);
            std::ptr::copy_nonoverlapping(words.as_ptr(), dst, literal);
        }
        at += literal;
        rest = &rest[RUN_HEADER + literal..];
    }
    // SAFETY: every payload is plain data (integers, floats and arrays of them, no
    // references, no enums, no bools), for which every bit pattern, all zeros included,
    // is a value.
    Some(unsafe { value.assume_init() })
}

/// The event a sample of the events topic is (None for a sample of another type).
pub fn as_event<T: Payload>(value: &T) -> Option<ProcessEvent> {
    let bytes = bytes_of(value);
    if bytes.len() != std::mem::size_of::<ProcessEvent>() {
        return None;
    }
    let mut e = std::mem::MaybeUninit::<ProcessEvent>::zeroed();
    // SAFETY: the sizes are equal; ProcessEvent is plain data (see `decode`).
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), e.as_mut_ptr().cast::<u8>(), bytes.len());
        Some(e.assume_init())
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
            assert_eq!(host_and_topic("d", &k), Some(("base", t)), "{k}");
            assert_eq!(host_and_topic("e", &k), None);
            assert_eq!(host_and_topic("dd", &k), None);
        }
        assert_eq!(host_and_topic("d", "tandem/d/data/base"), None);
        assert_eq!(host_and_topic("d", "tandem/d/data/base/nothing"), None);
        assert_eq!(alive_host("d", &alive("d", "right")), Some("right"));
        assert_eq!(alive_host("e", &alive("d", "right")), None);
    }

    fn encoded<T: Payload>(v: &T) -> Vec<u8> {
        let mut out = Vec::new();
        encode_into(v, &mut out);
        out
    }

    #[test]
    fn a_sample_crosses_bit_for_bit_without_its_zeros_and_a_longer_one_is_refused() {
        let mut s = PlantState::default();
        s.header.tick = 7;
        s.header.epoch = 99;
        s.robots[1].q[3] = -0.1234567890123;
        s.robots[15].qdot[0] = 1.0;
        s.max_stress_position_m = f64::MIN_POSITIVE;
        let bytes = encoded(&s);
        let back: PlantState = decode(&bytes).unwrap();
        assert_eq!(encoded(&back), bytes);
        assert_eq!(back, s);
        assert!(
            decode::<Command>(&bytes).is_none(),
            "runs past a command's end"
        );
        // The unused robots, the empty physics block at the state's end and every other
        // zero word do not cross (the default phase's unset action ticks do), and are
        // zeros again: 184 bytes of 9,600.
        assert!(
            bytes.len() * 20 < std::mem::size_of::<PlantState>(),
            "{}",
            bytes.len()
        );
        s.physics.store(1, &[2.5]).unwrap();
        let full = encoded(&s);
        assert!(full.len() > bytes.len());
        assert_eq!(decode::<PlantState>(&full), Some(s));
        // Nothing at all is the state of all zeros.
        let zeros: PlantState = decode(&[]).unwrap();
        assert!(encoded(&zeros).is_empty());
        // An odd offset: the buffer need not be aligned.
        let mut shifted = vec![0u8];
        shifted.extend_from_slice(&full);
        assert_eq!(decode::<PlantState>(&shifted[1..]), Some(s));
        // A cut run, a run past the end: refused.
        assert!(decode::<PlantState>(&full[..full.len() - 1]).is_none());
        assert!(decode::<PlantState>(&[0xff, 0xff, 1, 0, 0, 0, 0, 0, 0, 0, 0, 1]).is_none());
    }

    #[test]
    fn heartbeats_stay_on_their_host() {
        let beat = ProcessEvent::new(EventKind::Heartbeat, "controller.right", "");
        let end = ProcessEvent::new(EventKind::Shutdown, "plant", "tick 10");
        assert!(!crosses(&beat));
        assert!(crosses(&end));
    }
}
