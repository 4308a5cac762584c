//! The bus against real iceoryx2 services.
//!
//! Publishing a sample (loan, write, send, wake the consumers) and draining it allocate
//! nothing of ours once the ports are open.
//!
//! iceoryx2 0.10 itself allocates one small block per loan (`SampleMutUninit::new` wraps
//! the chunk's shared state in an `Rc`) and frees it when the sample is sent, so a send
//! costs exactly one allocation from the same size class, reused every time. The test
//! pins that number: any allocation of ours on top of it fails it.

use tandem_bus::{Bus, Run, PLANT_STATE};
use tandem_messages::{PlantState, Role};
use tandem_testkit::{allocations_in, CountingAlloc};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// A run of its own under this machine's temporary directory.
fn fresh_run() -> Run {
    let prefix = Run::fresh_prefix();
    let root = std::env::temp_dir().join("tandem").join(&prefix);
    Run::new(prefix, root)
}

/// Allocations iceoryx2 0.10 makes per published sample (see the module doc).
const ICEORYX2_PER_LOAN: usize = 1;

#[test]
fn sending_and_receiving_a_state_allocates_only_iceoryx2s_loan() {
    let run = fresh_run();
    let publisher = Bus::join(&run, &Role::Plant).unwrap();
    let subscriber = Bus::join(&run, &Role::controller("left")).unwrap();
    let services = publisher
        .create_all(&[Role::Plant, Role::controller("left")])
        .unwrap();
    let inbox = subscriber.inbox(&PLANT_STATE).unwrap();
    let wake = subscriber.wake().unwrap();
    let mut outbox = publisher
        .outbox(&PLANT_STATE, &[Role::controller("left")])
        .unwrap();
    let mut state = PlantState::default();
    let mut received = 0;
    // Warm-up: the first sends may set up connections.
    for k in 0..10 {
        state.header.tick = k;
        outbox.send(state).unwrap();
        received += inbox.drain(|_| ()).unwrap();
    }
    const SENDS: usize = 1000;
    let (mut sending, mut receiving, mut last) = (0, 0, 0);
    for k in 10..10 + SENDS as u64 {
        state.header.tick = k;
        sending += allocations_in(|| outbox.send(state).unwrap());
        receiving += allocations_in(|| {
            wake.poll().unwrap();
            received += inbox.drain(|s| last = s.header.tick).unwrap();
        });
    }
    assert_eq!(received, 10 + SENDS, "every sample arrives");
    assert_eq!(last, 9 + SENDS as u64);
    assert_eq!(
        receiving, 0,
        "receiving {SENDS} samples allocated {receiving} times"
    );
    assert_eq!(
        sending,
        SENDS * ICEORYX2_PER_LOAN,
        "{SENDS} sends allocated {sending} times: more than iceoryx2's own loans"
    );
    drop((outbox, inbox, wake, services, subscriber, publisher));
    run.remove_files().unwrap();
}

#[test]
fn a_wait_shorter_than_a_microsecond_returns_at_once() {
    let run = fresh_run();
    let bus = Bus::join(&run, &Role::Plant).unwrap();
    let services = bus.create_all(&[Role::Plant]).unwrap();
    let wake = bus.wake().unwrap();
    // A zero socket timeout means none: without the guard this wait never returns. A hang
    // detector, not a speed limit: the waits take microseconds.
    let (done, finished) = std::sync::mpsc::channel::<()>();
    let watchdog = std::thread::spawn(move || {
        if finished
            .recv_timeout(std::time::Duration::from_secs(30))
            .is_err()
        {
            eprintln!("a sub-microsecond wait blocked");
            std::process::exit(1);
        }
    });
    for d in [0, 1, 999] {
        assert!(!wake.wait(std::time::Duration::from_nanos(d)).unwrap());
    }
    done.send(()).unwrap();
    watchdog.join().unwrap();
    drop((wake, services, bus));
    run.remove_files().unwrap();
}

/// A logger that (re)starts gets what was sent before it joined, up to
/// `limits::RECORD_DEPTH` samples; a controller only the last `limits::HISTORY`, so that a
/// restarted one never acts on old ticks.
#[test]
fn a_late_logger_gets_the_recent_past_a_late_controller_only_the_present() {
    use tandem_bus::limits::{HISTORY, RECORD_DEPTH};
    let run = fresh_run();
    let plant = Bus::join(&run, &Role::Plant).unwrap();
    let services = plant.create_all(&[Role::Plant]).unwrap();
    let mut outbox = plant.outbox(&PLANT_STATE, &[]).unwrap();
    let sent = RECORD_DEPTH as u64 + 100;
    let mut state = PlantState::default();
    for k in 0..sent {
        state.header.tick = k;
        outbox.send(state).unwrap();
    }
    let logger = Bus::join(&run, &Role::Logger).unwrap();
    let controller = Bus::join(&run, &Role::controller("left")).unwrap();
    let logged = logger.inbox(&PLANT_STATE).unwrap();
    let controlled = controller.inbox(&PLANT_STATE).unwrap();
    outbox.refresh().unwrap();
    let ticks = |inbox: &tandem_bus::Inbox<PlantState>| {
        let mut t = Vec::new();
        inbox.drain(|s| t.push(s.header.tick)).unwrap();
        t
    };
    let expected: Vec<u64> = (sent - RECORD_DEPTH as u64..sent).collect();
    assert_eq!(
        ticks(&logged),
        expected,
        "the logger gets the last RECORD_DEPTH, in order"
    );
    assert_eq!(ticks(&controlled), [sent - 2, sent - 1][..HISTORY]);
    // Both keep receiving the present: the publisher's smaller preallocation suffices
    // while a deep buffer is full.
    for k in sent..sent + 2 * RECORD_DEPTH as u64 {
        state.header.tick = k;
        outbox.send(state).unwrap();
    }
    let logged_ticks = ticks(&logged);
    assert_eq!(logged_ticks.len(), RECORD_DEPTH);
    assert_eq!(
        *logged_ticks.last().unwrap(),
        sent + 2 * RECORD_DEPTH as u64 - 1
    );
    drop((
        logged, controlled, logger, controller, outbox, services, plant,
    ));
    let _ = run.remove_files();
}

/// A reader slower than its publisher (samples keep arriving while it drains) gets one
/// buffer per drain and the rest at the next: it goes on to its other inboxes meanwhile,
/// rather than draining one for ever while the others overflow.
#[test]
fn a_drain_takes_at_most_one_buffer_while_samples_keep_arriving() {
    use tandem_bus::limits::BUFFER;
    let run = fresh_run();
    let plant = Bus::join(&run, &Role::Plant).unwrap();
    let services = plant.create_all(&[Role::Plant]).unwrap();
    let mut outbox = plant.outbox(&PLANT_STATE, &[]).unwrap();
    let controller = Bus::join(&run, &Role::controller("left")).unwrap();
    let inbox = controller.inbox(&PLANT_STATE).unwrap();
    outbox.refresh().unwrap();
    let mut state = PlantState::default();
    let mut next = 0;
    for _ in 0..BUFFER {
        state.header.tick = next;
        outbox.send(state).unwrap();
        next += 1;
    }
    // One new sample for each one read, for three buffers' worth.
    let mut got = Vec::new();
    let n = inbox
        .drain(|s| {
            got.push(s.header.tick);
            if next < 4 * BUFFER as u64 {
                state.header.tick = next;
                outbox.send(state).unwrap();
                next += 1;
            }
        })
        .unwrap();
    assert_eq!(n, BUFFER);
    assert_eq!(got, (0..BUFFER as u64).collect::<Vec<_>>());
    let mut rest = Vec::new();
    inbox.drain(|s| rest.push(s.header.tick)).unwrap();
    assert_eq!(
        rest.first(),
        Some(&(BUFFER as u64)),
        "nothing lost, in order"
    );
    drop((inbox, controller, outbox, services, plant));
    let _ = run.remove_files();
}

#[test]
fn a_wait_is_woken_by_a_sample_sent_before_or_during_it_and_times_out_without_one() {
    use std::time::{Duration, Instant};
    let run = fresh_run();
    let subscriber = Bus::join(&run, &Role::controller("left")).unwrap();
    let services = subscriber
        .create_all(&[Role::Plant, Role::controller("left")])
        .unwrap();
    let inbox = subscriber.inbox(&PLANT_STATE).unwrap();
    let wake = subscriber.wake().unwrap();
    // The plant in a thread of its own (ports stay on the thread that made them): it
    // sends one state at once, and another once told to.
    let (go, told) = std::sync::mpsc::channel::<()>();
    let plant_run = run.clone();
    let plant = std::thread::spawn(move || {
        let bus = Bus::join(&plant_run, &Role::Plant).unwrap();
        let mut outbox = bus
            .outbox(&PLANT_STATE, &[Role::controller("left")])
            .unwrap();
        outbox.send(PlantState::default()).unwrap();
        told.recv().unwrap();
        std::thread::sleep(Duration::from_millis(50));
        outbox.send(PlantState::default()).unwrap();
        told.recv().unwrap();
    });
    // A generous bound, so that only a lost wake-up fails the test.
    const LONG: Duration = Duration::from_secs(30);
    let mut received = 0;
    while received == 0 {
        assert!(
            wake.wait(LONG).unwrap(),
            "the sample sent first wakes the wait"
        );
        received += inbox.drain(|_| ()).unwrap();
    }
    // Nothing sent: the wait times out, not before the time asked.
    let start = Instant::now();
    assert!(!wake.wait(Duration::from_millis(20)).unwrap());
    assert!(start.elapsed() >= Duration::from_millis(20));
    // Sent while the wait blocks: it wakes.
    go.send(()).unwrap();
    assert!(
        wake.wait(LONG).unwrap(),
        "a sample sent during the wait wakes it"
    );
    assert_eq!(inbox.drain(|_| ()).unwrap(), 1);
    go.send(()).unwrap();
    plant.join().unwrap();
    drop((wake, inbox, services, subscriber));
    run.remove_files().unwrap();
}
