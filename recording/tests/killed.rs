//! A recorder SIGKILLed between two flushes leaves a file that the standard readers read
//! whole up to the last flush: the mcap crate's own strict readers here, and the PyPI
//! `mcap` reader when it is installed.
//!
//! The recorder runs in a child process: this test binary started again with
//! `TANDEM_KILLED_RECORDER` set, which records, flushes, records more, says so and waits to
//! be killed.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use tandem_messages::topics::Msg;
use tandem_recording::{topics, Recorder};
use tandem_testkit::state;

const CHILD: &str = "TANDEM_KILLED_RECORDER";
/// States written and flushed before the kill, and written after the last flush.
const FLUSHED: u64 = 300;
const UNFLUSHED: u64 = 50;

/// The child: records, flushes, records on, and waits for SIGKILL.
fn record_until_killed(path: &Path) -> ! {
    let mut rec = Recorder::create(path, &tandem_testkit::mission("cooperative")).unwrap();
    for k in 0..FLUSHED {
        rec.record(Msg::State(&state(k))).unwrap();
    }
    rec.flush().unwrap();
    rec.sync();
    for k in FLUSHED..FLUSHED + UNFLUSHED {
        rec.record(Msg::State(&state(k))).unwrap();
    }
    println!("flushed");
    loop {
        std::thread::sleep(std::time::Duration::from_secs(1));
    }
}

/// Kills the child even when the test fails half-way.
struct Killed(std::process::Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the child recording to `path`, waits for its flush, SIGKILLs it.
fn killed_recording(path: &Path) {
    let child = Command::new(std::env::current_exe().unwrap())
        .args([
            "a_killed_recorder_is_read_whole_up_to_its_last_flush",
            "--exact",
            "--nocapture",
        ])
        .env(CHILD, path)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut child = Killed(child);
    let out = child.0.stdout.take().unwrap();
    let flushed = BufReader::new(out)
        .lines()
        .map_while(Result::ok)
        .any(|l| l.trim() == "flushed");
    assert!(flushed, "the recorder child never flushed");
    child.0.kill().unwrap(); // SIGKILL
    let status = child.0.wait().unwrap();
    assert!(!status.success(), "it was killed: {status}");
}

/// (topic, tick) of every message, read with the mcap crate's strict streaming reader:
/// any damaged record is an error.
fn messages(bytes: &[u8]) -> Vec<(String, u64)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.expect("every record of the file reads");
            let v = tandem_recording::encoding::json_of(&m).unwrap();
            let tick = tandem_recording::header_of(&v).map_or(u64::MAX, |h| h.tick);
            (m.channel.topic.clone(), tick)
        })
        .collect()
}

/// Counts messages with the PyPI reader's `make_reader` and `NonSeekingReader`, in their
/// default (log-time) order; None when Python or its `mcap` module is missing.
fn python_counts(path: &Path) -> Option<(usize, usize)> {
    const SCRIPT: &str = "import sys\n\
from mcap.reader import make_reader, NonSeekingReader\n\
with open(sys.argv[1], 'rb') as f:\n    a = sum(1 for _ in make_reader(f).iter_messages())\n\
with open(sys.argv[1], 'rb') as f:\n    b = sum(1 for _ in NonSeekingReader(f).iter_messages())\n\
print(a, b)\n";
    let probe = Command::new("python3").args(["-c", "import mcap"]).output();
    if !probe.is_ok_and(|o| o.status.success()) {
        return None;
    }
    let out = Command::new("python3")
        .args(["-c", SCRIPT])
        .arg(path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "the PyPI mcap reader failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut n = text.split_whitespace().map(|w| w.parse().unwrap());
    Some((n.next().unwrap(), n.next().unwrap()))
}

#[test]
fn a_killed_recorder_is_read_whole_up_to_its_last_flush() {
    if let Some(path) = std::env::var_os(CHILD) {
        record_until_killed(&PathBuf::from(path));
    }
    let dir = std::env::temp_dir().join(format!("tandem-killed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("killed.mcap");
    killed_recording(&path);

    let bytes = std::fs::read(&path).unwrap();
    let got = messages(&bytes);
    let states: Vec<u64> = got
        .iter()
        .filter(|(t, _)| t == topics::STATE)
        .map(|&(_, k)| k)
        .collect();
    assert_eq!(
        states,
        (0..FLUSHED).collect::<Vec<_>>(),
        "every state up to the flush, none after"
    );
    // The scene before the first state, and the frame transforms every 10 ms of the run.
    let dt = tandem_testkit::mission("cooperative").dt;
    let per_tf = (topics::TF_PERIOD_NS as f64 / (dt * 1e9)).round() as u64;
    let count = |topic: &str| got.iter().filter(|(t, _)| t == topic).count() as u64;
    assert_eq!(count(topics::SCENE), 1);
    assert_eq!(count(topics::TF), FLUSHED.div_ceil(per_tf));
    assert_eq!(got.len() as u64, FLUSHED + 1 + FLUSHED.div_ceil(per_tf));
    // The recording's channels and the LinearReader's view: complete records to the end.
    let last = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .map(|r| r.unwrap().opcode())
        .last();
    assert_eq!(last, Some(mcap::records::op::FOOTER));

    match python_counts(&path) {
        Some(counts) => {
            let n = got.len();
            assert_eq!(counts, (n, n), "make_reader, NonSeekingReader");
        }
        None => eprintln!(
            "skipped the PyPI check: python3 with the `mcap` module is missing (pip install mcap)"
        ),
    }
}
