//! A link between two hosts that a test can cut: a TCP proxy on loopback (std only) between
//! one host's `connect` endpoint and the other's `listen` one. Tests run at once, so a cut
//! touches only this proxy's connections, never the loopback.
//!
//! Two cuts, each for a while, then the link is whole again:
//! - [`Cut::Blackhole`], a pulled cable: connections stay open and nothing is forwarded
//!   either way (what was sent waits in the sockets' buffers, as TCP would retransmit it);
//!   new connections are accepted but carry nothing meanwhile;
//! - [`Cut::Reset`], a rebooted switch or peer: every connection is closed at once and new
//!   ones are closed as soon as accepted.
//!
//! A cut starts once the link has carried so many bytes from the listening side
//! ([`Link::cut_after`]; 0: at once): a point of the mission, whatever the load.

use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread;
use std::time::{Duration, Instant};

/// How a link is cut.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cut {
    /// Connections stay open, nothing crosses.
    Blackhole,
    /// Connections are closed, new ones too.
    Reset,
}

/// What the link did, for the test to check that its cut took effect.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// Connections forwarded (a reconnection makes more than one).
    pub connections: u64,
    /// Connections closed by a reset, or as soon as accepted during one.
    pub closed: u64,
    /// Bytes forwarded from the listening side (down) and to it (up).
    pub down: u64,
    pub up: u64,
    /// Bytes down when the cut started, and how long it lasted (None: never cut).
    pub cut_at: Option<u64>,
    pub cut_for: Option<Duration>,
}

/// A cut scheduled, or under way.
#[derive(Clone, Copy, Debug)]
struct Pending {
    kind: Cut,
    after_down: u64,
    length: Duration,
}

#[derive(Debug, Default)]
struct State {
    pending: Option<Pending>,
    /// The cut under way and its end.
    cut: Option<(Cut, Instant)>,
    /// Bumped by a reset: connections of an older generation end.
    generation: u64,
    /// The open connections' sockets, to close them at a reset.
    open: Vec<TcpStream>,
    report: Report,
    started: Option<Instant>,
}

impl State {
    fn cut_now(&self, kind: Cut, now: Instant) -> bool {
        matches!(self.cut, Some((k, end)) if k == kind && now < end)
    }

    /// Starts the pending cut if the link has carried enough.
    fn trigger(&mut self, now: Instant) {
        let Some(p) = self.pending else { return };
        if self.report.down < p.after_down {
            return;
        }
        self.pending = None;
        self.cut = Some((p.kind, now + p.length));
        self.started = Some(now);
        self.report.cut_at = Some(self.report.down);
        self.report.cut_for = Some(p.length);
        if p.kind == Cut::Reset {
            self.generation += 1;
            for s in self.open.drain(..) {
                let _ = s.shutdown(Shutdown::Both);
                self.report.closed += 1;
            }
        }
    }
}

struct Shared {
    upstream: SocketAddr,
    state: Mutex<State>,
    /// Told when a cut ends (and at every change): blackholed pumps wait on it.
    changed: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A cuttable TCP link to `upstream`, listening on a port of its own on 127.0.0.1.
pub struct Link {
    shared: Arc<Shared>,
    port: u16,
}

impl Link {
    /// A link to the listening endpoint `upstream`.
    pub fn to(upstream: SocketAddr) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let shared = Arc::new(Shared {
            upstream,
            state: Mutex::new(State::default()),
            changed: Condvar::new(),
        });
        let s = Arc::clone(&shared);
        thread::spawn(move || accept(&listener, &s));
        Self { shared, port }
    }

    /// The port to connect to instead of `upstream`'s.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Cuts the link for `length` once it has carried `bytes` from the listening side.
    pub fn cut_after(&self, bytes: u64, kind: Cut, length: Duration) {
        let mut st = self.shared.lock();
        st.pending = Some(Pending {
            kind,
            after_down: bytes,
            length,
        });
        st.trigger(Instant::now());
        drop(st);
        let s = Arc::clone(&self.shared);
        // Wakes the blackholed pumps when the cut ends.
        thread::spawn(move || loop {
            let mut st = s.lock();
            match st.cut {
                Some((_, end)) if Instant::now() >= end => {
                    st.cut = None;
                    s.changed.notify_all();
                    return;
                }
                Some((_, end)) => {
                    let left = end.saturating_duration_since(Instant::now());
                    drop(s.changed.wait_timeout(st, left));
                }
                None if st.pending.is_none() => return,
                None => drop(s.changed.wait_timeout(st, Duration::from_millis(50))),
            }
        });
    }

    /// What the link did so far.
    pub fn report(&self) -> Report {
        self.shared.lock().report.clone()
    }
}

/// Accepts connections for as long as the test runs, forwarding each to `upstream`.
fn accept(listener: &TcpListener, shared: &Arc<Shared>) {
    for conn in listener.incoming() {
        let Ok(down) = conn else { continue };
        let mut st = shared.lock();
        if st.cut_now(Cut::Reset, Instant::now()) {
            st.report.closed += 1;
            drop(st);
            let _ = down.shutdown(Shutdown::Both);
            continue;
        }
        drop(st);
        let Ok(up) = TcpStream::connect(shared.upstream) else {
            continue;
        };
        // As Zenoh's own sockets: a sample is a small write sent at once.
        for s in [&down, &up] {
            let _ = s.set_nodelay(true);
            let _ = s.set_read_timeout(Some(Duration::from_millis(20)));
        }
        let mut st = shared.lock();
        st.report.connections += 1;
        let generation = st.generation;
        st.open.extend([&down, &up].map(|s| s.try_clone().unwrap()));
        drop(st);
        for (from, to, downward) in [(&up, &down, true), (&down, &up, false)] {
            let (from, to) = (from.try_clone().unwrap(), to.try_clone().unwrap());
            let s = Arc::clone(shared);
            thread::spawn(move || pump(from, to, downward, generation, &s));
        }
    }
}

/// Forwards `from` to `to` until either closes or a reset ends this connection's
/// generation; waits while the link is blackholed (reading nothing more meanwhile).
fn pump(mut from: TcpStream, mut to: TcpStream, downward: bool, generation: u64, s: &Shared) {
    realtime();
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        let n = match from.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                if s.lock().generation != generation {
                    break;
                }
                continue;
            }
            Err(_) => break,
        };
        let mut st = s.lock();
        while st.generation == generation && st.cut_now(Cut::Blackhole, Instant::now()) {
            st = s
                .changed
                .wait_timeout(st, Duration::from_millis(50))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        if st.generation != generation {
            break;
        }
        drop(st);
        if to.write_all(&buf[..n]).is_err() {
            break;
        }
        let mut st = s.lock();
        if downward {
            st.report.down += n as u64;
        } else {
            st.report.up += n as u64;
        }
        st.trigger(Instant::now());
        if st.cut.is_some() {
            s.changed.notify_all();
        }
    }
    let _ = from.shutdown(Shutdown::Both);
    let _ = to.shutdown(Shutdown::Both);
}

/// The link runs beside real-time stacks: at the bridges' SCHED_FIFO priority, as a cable
/// would not wait for the CPU (best effort: unprivileged, it runs at normal priority).
fn realtime() {
    let param = libc::sched_param { sched_priority: 75 };
    // SAFETY: sched_setscheduler on the calling thread (0) with a valid sched_param only
    // reads `param`; a refusal is an error code, ignored.
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_FIFO, &param);
    }
}
