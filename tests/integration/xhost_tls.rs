//! Across hosts, secured: the two hosts of `configs/deploy/two_hosts_tls.toml` (mutual TLS,
//! Zenoh access control by certificate common name), each in its own mount namespace as in
//! `xhost`, while this test process attacks them with Zenoh sessions of its own: intruders
//! that subscribe to the plant's states and publish forged commands for the right arm,
//! encoded as the bridge encodes them. Against the plain TCP deployment the same intruder
//! reads the states and takes the arm over: the secured test is one that can fail.

use std::path::{Path, PathBuf};
use std::process::{Child, Output};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use tandem_bridge::wire;
use tandem_bus::TopicId;
use tandem_messages::{Command, PlantState, ARM_JOINTS};
use tandem_runfiles::{BridgeReport, HostSummary};
use zenoh::Wait;

use crate::common::{assert_same_as_sim, output_within, realtime_slot};
use crate::xhost::{host, needs_unshare, summary, HANG};

/// The forged joint velocity (rad/s, within every joint's limit): a state that carries it
/// for the right arm was moved by an intruder.
const FORGED_QDOT: f64 = 0.012_345;

/// The right arm, the one the intruders try to take over (robot 1 of the mission).
const RIGHT: u32 = 1;
/// The left arm's robot index (driven from `base`).
const LEFT: u32 = 0;

/// Blind forgeries per wait for a state: an intruder that reads nothing guesses the tick,
/// sweeping the ticks of a run faster than the plant steps, so that a sweep would meet the
/// plant's tick were its commands let in.
const SWEEP_BATCH: u64 = 10;
const SWEEP_TICKS: u64 = 16_384;

fn shipped(file: &str) -> String {
    let path = format!("{}/configs/deploy/{file}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path).unwrap()
}

/// A shipped deployment (`two_hosts.toml` or `two_hosts_tls.toml` and its Zenoh configs)
/// with this test's own ports and deployment name, and absolute certificate paths.
struct Deployment {
    file: PathBuf,
    name: String,
    base_port: u16,
    /// The endpoints' protocol: `tcp` or `tls`.
    proto: &'static str,
}

impl Deployment {
    fn write(dir: &Path, shipped_file: &str, slot: u16) -> Deployment {
        let shipped_name = shipped_file.trim_end_matches(".toml");
        let name = format!("xtls{}_{slot}", std::process::id());
        let base_port = 40_000 + (std::process::id() % 2_000) as u16 * 10 + slot * 2;
        let ports = |t: String| {
            t.replace("7447", &base_port.to_string())
                .replace("7448", &(base_port + 1).to_string())
        };
        let text = ports(shipped(shipped_file)).replace(
            &format!("name = \"{shipped_name}\""),
            &format!("name = \"{name}\""),
        );
        std::fs::create_dir_all(dir.join("tls")).unwrap();
        for h in ["base", "right"] {
            let certs = format!("{}/configs/deploy/tls/", env!("CARGO_MANIFEST_DIR"));
            let json = shipped(&format!("tls/{h}.json5"))
                .replace("\"configs/deploy/tls/", &format!("\"{certs}"))
                .replace(&format!("/{shipped_name}/"), &format!("/{name}/"));
            std::fs::write(dir.join(format!("tls/{h}.json5")), json).unwrap();
        }
        let file = dir.join("deploy.toml");
        std::fs::write(&file, &text).unwrap();
        let proto = if text.contains("\"tls/127.0.0.1") {
            "tls"
        } else {
            "tcp"
        };
        Deployment {
            file,
            name,
            base_port,
            proto,
        }
    }

    /// The endpoint of host `base`'s bridge.
    fn base_endpoint(&self) -> String {
        format!("{}/127.0.0.1:{}", self.proto, self.base_port)
    }
}

/// How an intruder presents itself.
#[derive(Clone, Copy, Debug)]
enum Credentials {
    /// Plain TCP, nothing to present.
    None,
    /// TLS trusting the hosts' CA, without a client certificate.
    NoCertificate,
    /// TLS with a client certificate of `configs/deploy/tls` (`intruder`, `impostor-right`).
    Certificate(&'static str),
}

/// What an intruder achieved.
#[derive(Debug, Default)]
struct Loot {
    /// Whether its session opened (a Zenoh transport with a bridge).
    connected: bool,
    /// Plant states it received.
    states: u64,
    /// Whether a state showed the right arm at the forged velocity.
    moved_the_arm: bool,
    /// Forged commands it put.
    forged: u64,
}

/// The Zenoh session of an intruder: a client of `base`'s bridge (a client's puts go to
/// its peer whether or not a subscriber was declared to it, so that only the bridge's
/// access control can stop them).
fn intruder_config(endpoint: &str, credentials: Credentials) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    let mut set = |k: &str, v: String| c.insert_json5(k, &v).unwrap();
    set("mode", "\"client\"".into());
    set("connect/endpoints", format!("[\"{endpoint}\"]"));
    set("scouting/multicast/enabled", "false".into());
    // Give up one attempt soon and try again (the hosts may not listen yet).
    set("connect/timeout_ms", "500".into());
    let tls = format!("{}/configs/deploy/tls", env!("CARGO_MANIFEST_DIR"));
    match credentials {
        Credentials::None => {}
        Credentials::NoCertificate => {
            set(
                "transport/link/tls/root_ca_certificate",
                format!("\"{tls}/ca.pem\""),
            );
        }
        Credentials::Certificate(name) => {
            set(
                "transport/link/tls/root_ca_certificate",
                format!("\"{tls}/ca.pem\""),
            );
            set("transport/link/tls/enable_mtls", "true".into());
            set(
                "transport/link/tls/connect_certificate",
                format!("\"{tls}/{name}.pem\""),
            );
            set(
                "transport/link/tls/connect_private_key",
                format!("\"{tls}/{name}-key.pem\""),
            );
        }
    }
    c
}

/// A command for the right arm at `tick`, from the newest epoch there can be (the plant's
/// epoch gate would then refuse the real controller's), at the forged velocity.
fn forged(tick: u64, seq: u64, (epoch, robot): Forge) -> Vec<u8> {
    let mut c = Command {
        robot,
        qdot: [FORGED_QDOT; ARM_JOINTS],
        ..Command::default()
    };
    c.header.tick = tick;
    c.header.seq = seq;
    c.header.epoch = match epoch {
        // Newer than the real controller's start: the plant takes it for a restart.
        Epoch::Plausible => tandem_bus::wall_ns(),
        Epoch::Max => u64::MAX,
    };
    let mut bytes = Vec::new();
    wire::encode_into(&c, &mut bytes);
    bytes
}

/// Until `stop`: connects to `base`'s bridge, subscribes to the plant's states and puts
/// forged commands on the right host's command key, for the tick of every state it reads
/// and, blindly, for the ticks of a sweep.
fn intrude(
    deploy: &Deployment,
    (credentials, forges): Intruder,
    stop: &AtomicBool,
    moved: &AtomicBool,
) -> Loot {
    let mut loot = Loot::default();
    let session = loop {
        if stop.load(Ordering::Relaxed) {
            return loot;
        }
        match zenoh::open(intruder_config(&deploy.base_endpoint(), credentials)).wait() {
            Ok(s) => break s,
            // Not faster: Zenoh's TLS listener pauses 100 ms after each failed handshake.
            Err(_) => std::thread::sleep(Duration::from_millis(500)),
        }
    };
    loot.connected = true;
    let states = session
        .declare_subscriber(wire::key(&deploy.name, "base", TopicId::State))
        .wait()
        .unwrap();
    let commands = wire::key(&deploy.name, "right", TopicId::Command);
    let put = |tick: u64, loot: &mut Loot| {
        let Some(forge) = forges else {
            return;
        };
        loot.forged += 1;
        // A put refused locally (the session closing) is no harm done.
        let _ = session
            .put(&commands, forged(tick, loot.forged, forge))
            .wait();
    };
    let mut sweep = 0;
    while !stop.load(Ordering::Relaxed) {
        match states.recv_timeout(Duration::from_millis(1)) {
            Ok(Some(sample)) => {
                loot.states += 1;
                let bytes = sample.payload().to_bytes();
                if let Some(s) = wire::decode::<PlantState>(&bytes) {
                    let robot = forges.map_or(RIGHT, |(_, r)| r);
                    let arm = &s.robots[robot as usize];
                    if arm.qdot == [FORGED_QDOT; ARM_JOINTS] {
                        loot.moved_the_arm = true;
                        moved.store(true, Ordering::Relaxed);
                    }
                    put(s.header.tick, &mut loot);
                }
            }
            Ok(None) | Err(_) => {
                for _ in 0..SWEEP_BATCH {
                    put(sweep, &mut loot);
                    sweep = (sweep + 1) % SWEEP_TICKS;
                }
            }
        }
    }
    loot
}

/// The epoch a forged command claims.
#[derive(Clone, Copy, Debug)]
enum Epoch {
    /// The wall clock when it is forged: as a restarted controller's would be.
    Plausible,
    /// `u64::MAX`, which no process can have (refused by every receiver).
    Max,
}

/// What forged commands claim: their epoch and their robot.
type Forge = (Epoch, u32);

/// An intruder: how it presents itself, and the commands it forges (None: it only reads).
type Intruder = (Credentials, Option<Forge>);

/// Intruders attacking `deploy` from threads of this process until [`Intruders::stop`].
struct Intruders {
    stop: Arc<AtomicBool>,
    /// Set by the first intruder that saw the right arm at the forged velocity.
    moved: Arc<AtomicBool>,
    threads: Vec<(Intruder, JoinHandle<Loot>)>,
}

impl Intruders {
    fn start(deploy: &Arc<Deployment>, who: &[Intruder]) -> Intruders {
        let stop = Arc::new(AtomicBool::new(false));
        let moved = Arc::new(AtomicBool::new(false));
        let threads = who
            .iter()
            .map(|&c| {
                let (d, s, m) = (Arc::clone(deploy), Arc::clone(&stop), Arc::clone(&moved));
                (c, std::thread::spawn(move || intrude(&d, c, &s, &m)))
            })
            .collect();
        Intruders {
            stop,
            moved,
            threads,
        }
    }

    /// Whether every intruder is still at it.
    fn any_ended(&self) -> bool {
        self.threads.iter().any(|(_, t)| t.is_finished())
    }

    fn stop(self) -> Vec<(Intruder, Loot)> {
        self.stop.store(true, Ordering::Relaxed);
        self.threads
            .into_iter()
            .map(|(c, t)| (c, t.join().expect("an intruder thread panicked")))
            .collect()
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Both hosts of `deploy`, the right one first, to their ends.
fn run_both(deploy: &Path, dir: &Path) -> (Output, Output) {
    let right = host("right", deploy, dir, &[]);
    let base = output_within(host("base", deploy, dir, &[]), HANG, "base");
    (base, output_within(right, HANG, "right"))
}

#[test]
fn lockstep_over_mtls_and_acl_equals_tandem_sim_and_intruders_get_and_move_nothing() {
    needs_unshare!();
    // Two hosts' stacks and bridges load both cores: not beside a real-time run.
    let _rt = realtime_slot();
    let dir = crate::common::run_dir("xhost_tls", "secured");
    let deploy = Arc::new(Deployment::write(&dir, "two_hosts_tls.toml", 0));
    assert_eq!(deploy.proto, "tls");
    let intruders = Intruders::start(
        &deploy,
        &[
            // The hosts' CA, a name their access control does not allow: only reading
            // (its forgeries do get in: the ignored test below).
            (Credentials::Certificate("intruder"), None),
            // The name of a host, signed by another CA.
            (
                Credentials::Certificate("impostor-right"),
                Some((Epoch::Plausible, RIGHT)),
            ),
            (Credentials::NoCertificate, Some((Epoch::Plausible, RIGHT))),
        ],
    );
    let (base, right) = run_both(&deploy.file, &dir);
    let still_at_it = !intruders.any_ended();
    let loot = intruders.stop();
    assert!(still_at_it, "an intruder gave up during the run: {loot:?}");
    assert!(base.status.success(), "base failed:\n{}", stderr(&base));
    assert!(right.status.success(), "right failed:\n{}", stderr(&right));
    assert!(
        HostSummary::read(&dir.join("right"))
            .unwrap()
            .plant_finished
    );
    // Every forged command was refused: the run is the simulation's, bit for bit.
    assert_same_as_sim("cooperative", &summary(&dir));
    for (who, l) in &loot {
        assert_eq!(l.states, 0, "{who:?} read the plant's states: {l:?}");
        assert!(!l.moved_the_arm, "{who:?}: {l:?}");
    }
    let [(_, intruder), (_, impostor), (_, anonymous)] = &loot[..] else {
        unreachable!()
    };
    // TLS let in the certificate of the hosts' CA: the access control refused its
    // subscription (the loop above). TLS refused the others.
    assert!(intruder.connected, "intruder: {intruder:?}");
    assert!(!impostor.connected, "another CA's certificate let in");
    assert!(
        !anonymous.connected,
        "a TLS client without a certificate let in"
    );
}

/// Stops a host's supervisor (SIGTERM: it stops its processes in order) and reaps it.
fn stop_host(mut child: Child) -> Output {
    if child.try_wait().unwrap().is_none() {
        let pid = libc::pid_t::try_from(child.id()).unwrap();
        // SAFETY: kill(2) has no memory effects; `pid` is our own child, not yet reaped.
        unsafe { libc::kill(pid, libc::SIGTERM) };
    }
    child.wait_with_output().unwrap()
}

#[test]
fn without_tls_the_same_intruder_reads_the_states_and_takes_the_right_arm_over() {
    needs_unshare!();
    let _rt = realtime_slot();
    let dir = crate::common::run_dir("xhost_tls", "plain");
    let deploy = Arc::new(Deployment::write(&dir, "two_hosts.toml", 1));
    assert_eq!(deploy.proto, "tcp");
    let intruders = Intruders::start(
        &deploy,
        &[(Credentials::None, Some((Epoch::Plausible, RIGHT)))],
    );
    let right = host("right", &deploy.file, &dir, &[]);
    let mut base = host("base", &deploy.file, &dir, &[]);
    // Until the intruder has moved the arm, or the run ended without that.
    while !intruders.moved.load(Ordering::Relaxed)
        && !intruders.any_ended()
        && base.try_wait().unwrap().is_none()
    {
        std::thread::sleep(Duration::from_millis(50));
    }
    let loot = intruders.stop();
    let base = stop_host(base);
    let right = stop_host(right);
    let (_, l) = &loot[0];
    assert!(l.connected, "the intruder never reached the bridge: {l:?}");
    assert!(
        l.states > 0,
        "no state read without TLS: the secured test proves nothing\nbase:\n{}\nright:\n{}",
        stderr(&base),
        stderr(&right)
    );
    assert!(
        l.moved_the_arm,
        "the forged commands did not move the arm: {l:?}"
    );
}

#[test]
fn an_intruder_with_a_certificate_of_the_trusted_ca_and_another_name_moves_nothing() {
    needs_unshare!();
    let _rt = realtime_slot();
    let dir = crate::common::run_dir("xhost_tls", "trusted_intruder");
    let deploy = Arc::new(Deployment::write(&dir, "two_hosts_tls.toml", 2));
    let intruders = Intruders::start(
        &deploy,
        &[(
            Credentials::Certificate("intruder"),
            Some((Epoch::Plausible, RIGHT)),
        )],
    );
    // Its commands claim a newer epoch than the real controller's: one let in would take
    // the arm over, and lockstep would no longer equal `tandem sim`.
    let (base, right) = run_both(&deploy.file, &dir);
    let loot = intruders.stop();
    assert!(base.status.success(), "base failed:\n{}", stderr(&base));
    assert!(right.status.success(), "right failed:\n{}", stderr(&right));
    assert_same_as_sim("cooperative", &summary(&dir));
    assert_eq!(loot[0].1.states, 0, "{loot:?}");
}

/// A lockstep run of the plain TCP deployment in test `slot` while one intruder forges
/// `forge`: both hosts succeed, the intruder put commands and moved nothing, the run
/// equals `tandem sim`; base's bridge report and stderr.
fn forged_at_the_bridge(name: &str, slot: u16, forge: Forge) -> (BridgeReport, String) {
    let dir = crate::common::run_dir("xhost_tls", name);
    let deploy = Arc::new(Deployment::write(&dir, "two_hosts.toml", slot));
    let intruders = Intruders::start(&deploy, &[(Credentials::None, Some(forge))]);
    let (base, right) = run_both(&deploy.file, &dir);
    let loot = intruders.stop();
    assert!(base.status.success(), "base failed:\n{}", stderr(&base));
    assert!(right.status.success(), "right failed:\n{}", stderr(&right));
    let (_, l) = &loot[0];
    assert!(l.connected && l.forged > 0, "{l:?}");
    assert!(!l.moved_the_arm, "{l:?}");
    let s = summary(&dir);
    assert_same_as_sim("cooperative", &s);
    (s.bridge.expect("the base bridge's report"), stderr(&base))
}

#[test]
fn without_tls_forged_commands_of_an_impossible_epoch_are_dropped_by_the_bridge() {
    needs_unshare!();
    let _rt = realtime_slot();
    // The same intruder as above, its commands of epoch u64::MAX: once admitted, such a
    // command would lock the real controller out for the whole run.
    let (bridge, base) = forged_at_the_bridge("epoch", 3, (Epoch::Max, RIGHT));
    assert!(bridge.misfits_dropped > 0, "{bridge:?}");
    let told = "cannot be of this run (epoch is 18446744073709551615";
    assert!(base.contains(told), "{base}");
}

#[test]
fn without_tls_a_host_forging_commands_for_another_hosts_arm_moves_nothing() {
    needs_unshare!();
    let _rt = realtime_slot();
    // As a compromised `right` could: on right's own command key (the only one the access
    // control would let it put on), plausible commands for the left arm, base's.
    let (bridge, _) = forged_at_the_bridge("not_theirs", 4, (Epoch::Plausible, LEFT));
    assert!(bridge.not_theirs_dropped > 0, "{bridge:?}");
}

/// The access control alone, without root and without the stack: `base`'s and `right`'s
/// Zenoh sessions opened from the shipped TLS files (the bridges' own configuration), and a
/// client with a certificate of the same CA and another name. Puts on right's command key
/// reach base's subscriber from right (the control) and never from the intruder.
#[test]
fn the_access_control_passes_the_peers_puts_and_denies_a_trusted_ca_intruders() {
    use tandem_bridge::session::config_of;
    let dir = crate::common::run_dir("xtls", "acl");
    let deploy = Deployment::write(&dir, "two_hosts_tls.toml", 5);
    let hosts = tandem_deploy::Deploy::load(&deploy.file).unwrap();
    let open = |name: &str| {
        let config = config_of(hosts.host(name).unwrap()).unwrap();
        zenoh::open(config).wait().unwrap()
    };
    let base = open("base");
    let key = wire::key(&deploy.name, "right", TopicId::Command);
    let heard = base.declare_subscriber(&key).wait().unwrap();
    let right = open("right");
    let intruder = zenoh::open(intruder_config(
        &deploy.base_endpoint(),
        Credentials::Certificate("intruder"),
    ))
    .wait()
    .unwrap();
    let (mut from_right, mut from_intruder) = (0, 0);
    // Both send for 3 s after the peer's first put arrived (the sessions meet first).
    let mut until = None;
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while until.is_none_or(|u| std::time::Instant::now() < u) {
        assert!(
            std::time::Instant::now() < deadline,
            "right's puts never arrived"
        );
        right.put(&key, "right").wait().unwrap();
        intruder.put(&key, "intruder").wait().unwrap();
        while let Ok(Some(sample)) = heard.try_recv() {
            match &*sample.payload().to_bytes() {
                b"right" => from_right += 1,
                _ => from_intruder += 1,
            }
            until.get_or_insert(std::time::Instant::now() + Duration::from_secs(3));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // The intruder was in session with base all along (its puts were refused there).
    let info = intruder.info();
    let met = info.peers_zid().wait().chain(info.routers_zid().wait());
    assert!(
        met.into_iter().any(|z| z == base.zid()),
        "no session with base"
    );
    assert!(from_right >= 50, "{from_right} of right's puts arrived");
    assert_eq!(from_intruder, 0, "the intruder's puts arrived");
}
