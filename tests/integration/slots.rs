//! A same-user client that takes every publisher and subscriber slot it can get on the
//! run's services and keeps taking each slot that frees up (issue 27's adversary). With
//! the run's own /dev/shm (`--bus private`, the default where permitted) it finds none of
//! the run's services: a killed controller comes back, the mission completes and an
//! observer joins. On a shared bus (the control) the same client stops the restart, and
//! the run names it by pid and command.

use std::any::Any;
use std::path::Path;
use std::process::{Command, Stdio};
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use tandem_bus::{Run, Topic, TopicId, Visit};
use tandem_messages::{Payload, PlantState, Role};
use tandem_runfiles::RunInfo;

use crate::common::{self, realtime_slot};

fn run_dir(name: &str) -> std::path::PathBuf {
    common::run_dir("slots", name)
}

/// The client: the ports it holds, and how many plant states it read.
struct Hog {
    stop: Arc<AtomicBool>,
    states: Arc<AtomicUsize>,
    thread: JoinHandle<usize>,
}

/// A topic's service, opened once it exists (it takes a publisher and a subscriber on
/// each call): iceoryx2 directly, as a client written from docs/ABI.md would.
type Taker = Box<dyn FnMut(&mut Vec<Box<dyn Any>>)>;

struct Open(Rc<Node<ipc::Service>>);

impl Visit for Open {
    type Out = Taker;
    fn visit<T: Payload>(self, topic: Topic<T>) -> Taker {
        let node = self.0;
        let name = ServiceName::new(topic.name).unwrap();
        let mut service = None;
        Box::new(move |held| {
            if service.is_none() {
                service = node
                    .service_builder(&name)
                    .publish_subscribe::<T>()
                    .open()
                    .ok();
            }
            let Some(s) = &service else { return };
            if let Ok(p) = s.publisher_builder().create() {
                held.push(Box::new(p));
            }
            if let Ok(p) = s.subscriber_builder().create() {
                held.push(Box::new(p));
            }
        })
    }
}

impl Hog {
    /// Starts taking the slots of the run `info` names, from outside the run (this
    /// process is not a child of its supervisor and has not joined its namespace).
    fn start(info: &RunInfo) -> Self {
        let config = Run::new(info.prefix.as_str(), info.root.as_path())
            .config()
            .unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let states = Arc::new(AtomicUsize::new(0));
        let (s, n) = (stop.clone(), states.clone());
        let thread = std::thread::spawn(move || {
            let node = Rc::new(
                NodeBuilder::new()
                    .config(&config)
                    .create::<ipc::Service>()
                    .unwrap(),
            );
            let mut takers: Vec<Taker> = TopicId::ALL
                .iter()
                .map(|id| id.visit(Open(node.clone())))
                .collect();
            let mut held: Vec<Box<dyn Any>> = Vec::new();
            while !s.load(Ordering::Relaxed) {
                for take in &mut takers {
                    take(&mut held);
                }
                n.fetch_add(states_read(&held), Ordering::Relaxed);
                std::thread::sleep(Duration::from_micros(500));
            }
            held.len()
        });
        Self {
            stop,
            states,
            thread,
        }
    }

    /// Stops; the number of ports it held and of plant states it read.
    fn stop(self) -> (usize, usize) {
        self.stop.store(true, Ordering::Relaxed);
        let held = self.thread.join().unwrap();
        (held, self.states.load(Ordering::Relaxed))
    }
}

/// Plant states received by the subscribers in `held`.
fn states_read(held: &[Box<dyn Any>]) -> usize {
    held.iter()
        .filter_map(|h| h.downcast_ref::<Subscriber<ipc::Service, PlantState, ()>>())
        .map(|s| std::iter::from_fn(|| s.receive().ok().flatten()).count())
        .sum()
}

/// A real-time cooperative launch in `dir` on `--bus bus` whose left controller is killed
/// at 5 s, and its run info once it has its services.
fn killed_controller_run(dir: &Path, bus: &str) -> (std::process::Child, RunInfo) {
    let args = [
        "--mode",
        "realtime",
        "--inject",
        "kill:controller.left@5.0",
        "--bus",
        bus,
    ];
    let sup = common::launch("cooperative", dir, &args).spawn().unwrap();
    (sup, common::run_info(dir))
}

/// `tandem top DIR --once 1`'s screen; the observer must have joined.
fn top_joins(dir: &Path) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("top")
        .arg(dir)
        .args(["--once", "1"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "top: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn a_client_hogging_slots_outside_the_run_stops_no_restart_and_no_observer() {
    let _rt = realtime_slot();
    let dir = run_dir("private");
    let (sup, info) = killed_controller_run(&dir, "private");
    assert!(info.namespace.is_some(), "{info:?}");
    let hog = Hog::start(&info);
    std::thread::sleep(Duration::from_secs(2));
    let top = top_joins(&dir);
    let out = common::output_within(sup, Duration::from_secs(120), "the launch");
    let (held, states) = hog.stop();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // It found none of the run's services: no slot taken, nothing read.
    assert_eq!((held, states), (0, 0), "ports held, states read");
    assert!(top.lines().any(|l| l.starts_with("plant")), "{top}");
    let s = common::summary(&dir);
    assert!(s.summary.completed);
    let left = s
        .faults
        .iter()
        .find(|f| f.target == Role::controller("left"))
        .unwrap();
    assert!(left.restart_ms.is_some(), "came back: {left:?}");
    assert!(left.max_grasp_stress_m <= 1e-3, "{left:?}");
}

#[test]
fn on_a_shared_bus_a_client_hogging_slots_is_named_by_pid_and_command() {
    let _rt = realtime_slot();
    let dir = run_dir("shared");
    let (sup, info) = killed_controller_run(&dir, "shared");
    assert_eq!(info.namespace, None);
    // The stack is up (its processes hold their slots) before the client starts.
    common::wait_for_recorded_tick(&dir, 1000, Duration::from_secs(60));
    let hog = Hog::start(&info);
    let out = common::output_within(sup, Duration::from_secs(120), "the launch");
    let (held, states) = hog.stop();
    let err = String::from_utf8_lossy(&out.stderr);
    // The control: the same client on the host's /dev/shm reads the run and takes the
    // slot the killed controller left, so its restart fails...
    assert!(
        held > 0 && states > 1000,
        "{held} ports held, {states} states read"
    );
    assert!(!out.status.success(), "{err}");
    // ...and the refusal names it (shown with --nocapture: docs/RELIABILITY.md quotes it).
    let me = std::process::id();
    let named =
        format!("by the run's processes; the others by processes outside the run: pid {me} `");
    let refusal = err.lines().find(|l| l.contains(&named));
    assert!(refusal.is_some(), "{err}");
    eprintln!("{}", refusal.unwrap_or_default());
}

/// Whether this process may run a command as another user (root, as CI).
fn may_switch_user() -> bool {
    // SAFETY: geteuid cannot fail.
    unsafe { libc::geteuid() == 0 }
}

/// `tandem ARGS` as user `nobody` (65534): its output.
fn as_nobody(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new("setpriv")
        .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"])
        .arg(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

/// Another OS user, even with the run in the host's /dev/shm (`--bus shared`): its
/// observers cannot open the run's services (the files are root's own, 0600 / 0400 /
/// 0750), and the run completes as if nobody had tried.
#[test]
fn another_user_can_open_none_of_a_shared_runs_services() {
    if !may_switch_user() {
        eprintln!("skipped: running a client as another user needs root (as CI has)");
        return;
    }
    let _rt = realtime_slot();
    let dir = run_dir("other-user");
    let sup = common::launch(
        "cooperative",
        &dir,
        &["--mode", "realtime", "--bus", "shared"],
    )
    .spawn()
    .unwrap();
    common::run_info(&dir);
    common::wait_for_recorded_tick(&dir, 1000, Duration::from_secs(60));
    let d = dir.as_os_str();
    let top = as_nobody(&["top".as_ref(), d, "--once".as_ref(), "1".as_ref()]);
    let record = as_nobody(&["record".as_ref(), d, "--duration".as_ref(), "1".as_ref()]);
    let out = common::output_within(sup, Duration::from_secs(120), "the launch");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (what, o) in [("top", &top), ("record", &record)] {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{what} as nobody joined: {err}");
        assert!(err.contains("ermission denied"), "{what}: {err}");
    }
    let s = common::summary(&dir);
    assert!(s.summary.completed);
    assert!(s.summary.grasp_stress.unwrap().max_position_m < 1e-4);
}
