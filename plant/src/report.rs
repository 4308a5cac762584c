//! A fault of the plant as an event, its text written in place: no allocation, even when
//! every robot is held every tick of an outage.

use std::fmt::{self, Write};

use tandem_messages::ProcessEvent;

use crate::{Fault, FaultKind};

/// `fmt::Write` into a fixed byte buffer: what does not fit is cut off (at a character
/// boundary), the rest of the buffer is left as it was (zero padding stays).
pub struct FixedText<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl<'a> FixedText<'a> {
    /// Writes from the start of `buf`.
    pub fn new(buf: &'a mut [u8]) -> Self {
        Self { buf, len: 0 }
    }

    /// Bytes written.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing was written.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl Write for FixedText<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let room = self.buf.len() - self.len;
        let mut n = s.len().min(room);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

/// The event of fault `f`: a fault of the plant at its tick, `code` the robot, the text
/// saying what was done. No allocation.
pub fn fault_event(f: &Fault) -> ProcessEvent {
    let mut e = ProcessEvent::fault("plant", f.tick, "");
    e.code = f.robot as i32;
    let mut text = FixedText::new(&mut e.text);
    // Writing into a FixedText never fails (it cuts off instead).
    let _ = match f.kind {
        FaultKind::NonFinite => write!(
            text,
            "tick {}: robot {} non-finite command, held",
            f.tick, f.robot
        ),
        FaultKind::Saturated => write!(
            text,
            "tick {}: robot {} command scaled by {:.3} to the limits",
            f.tick, f.robot, f.scale
        ),
        FaultKind::Missing => write!(
            text,
            "tick {}: robot {} no fresh command, held",
            f.tick, f.robot
        ),
    };
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::{EventKind, EVENT_TEXT};

    fn fault(kind: FaultKind, scale: f64) -> Fault {
        Fault {
            tick: 1234,
            robot: 1,
            kind,
            scale,
        }
    }

    #[test]
    fn the_event_names_the_robot_the_tick_and_what_was_done() {
        let e = fault_event(&fault(FaultKind::NonFinite, 0.0));
        assert!(e.is(EventKind::Fault));
        assert_eq!((e.header.tick, e.code), (1234, 1));
        assert_eq!(e.process_name(), "plant");
        assert_eq!(e.text(), "tick 1234: robot 1 non-finite command, held");
        assert_eq!(
            fault_event(&fault(FaultKind::Saturated, 0.49876)).text(),
            "tick 1234: robot 1 command scaled by 0.499 to the limits"
        );
        assert_eq!(
            fault_event(&fault(FaultKind::Missing, 0.0)).text(),
            "tick 1234: robot 1 no fresh command, held"
        );
    }

    #[test]
    fn writing_the_text_never_allocates() {
        let faults = [
            fault(FaultKind::NonFinite, 0.0),
            fault(FaultKind::Saturated, 0.5),
            fault(FaultKind::Missing, 0.0),
        ];
        let mut sink = 0;
        let n = tandem_testkit::allocations_in(|| {
            for f in &faults {
                sink += fault_event(f).text[0] as usize;
            }
        });
        assert_eq!(n, 0);
        assert!(sink > 0);
    }

    #[test]
    fn a_text_too_long_is_cut_at_a_character_boundary() {
        let mut buf = [0u8; 5];
        let mut t = FixedText::new(&mut buf);
        t.write_str("abçdé").unwrap();
        assert_eq!(t.len(), 5);
        t.write_str("more").unwrap();
        assert_eq!(&buf, "abçd".as_bytes());
        let mut full = [0u8; EVENT_TEXT];
        let mut t = FixedText::new(&mut full);
        write!(t, "{}", "x".repeat(2 * EVENT_TEXT)).unwrap();
        assert_eq!(t.len(), EVENT_TEXT);
    }
}
