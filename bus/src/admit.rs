//! Who may publish what a process of a run consumes: the run's own processes only (its
//! supervisor and the supervisor's children), told apart by the pid iceoryx2 writes into
//! every publisher id. A sample of any other publisher is dropped, and the publisher is
//! reported once. This guards against a same-user client that was not started by the
//! run; the security boundary itself is the OS user (docs/RELIABILITY.md).

use std::cell::{Cell, RefCell};
use std::sync::{Arc, Mutex};

use iceoryx2_bb_posix::unique_system_id::UniqueSystemId;

/// Publishers remembered per inbox (each process of a run publishes once per life).
const KNOWN: usize = 16;

/// A publisher's standing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Standing {
    /// A process of the run: its samples are delivered.
    Run,
    /// A live process outside the run: its samples are dropped.
    Foreign,
    /// A process that is gone (a dead process's samples): dropped, not reported.
    Gone,
}

/// The run a process belongs to, as a pid: its supervisor's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Admission {
    supervisor: Option<u32>,
    /// A process of the run whose samples are left out all the same (a bridge's own).
    except: Option<u32>,
}

impl Admission {
    /// Every publisher is admitted (observers outside the run: `tandem top`, `record`).
    pub const ANYONE: Admission = Admission {
        supervisor: None,
        except: None,
    };

    /// Only the supervisor `pid` and its children.
    pub fn run_of(supervisor: u32) -> Self {
        Self {
            supervisor: Some(supervisor),
            except: None,
        }
    }

    /// The same, but the samples of process `pid` are left out (a bridge reading what it
    /// does not republish itself).
    pub fn excluding(self, pid: u32) -> Self {
        Self {
            except: Some(pid),
            ..self
        }
    }

    /// The standing of a publisher created by process `pid`, whose parent `parent_of`
    /// tells (`None`: the process is gone).
    pub fn standing(self, pid: u32, parent_of: impl Fn(u32) -> Option<u32>) -> Standing {
        if self.except == Some(pid) {
            return Standing::Gone;
        }
        let Some(s) = self.supervisor else {
            return Standing::Run;
        };
        if pid == s {
            return Standing::Run;
        }
        match parent_of(pid) {
            Some(p) if p == s => Standing::Run,
            Some(_) => Standing::Foreign,
            None => Standing::Gone,
        }
    }
}

/// The parent pid of live process `pid` (field 4 of `/proc/<pid>/stat`).
pub fn parent_of(pid: u32) -> Option<u32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: skip past it.
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(1)?.parse().ok()
}

/// The command line of `pid` (at most 80 characters), or `?` when it is gone.
pub fn command_of(pid: u32) -> String {
    let Ok(raw) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
        return "?".into();
    };
    let words: Vec<String> = raw
        .split(|b| *b == 0)
        .filter(|w| !w.is_empty())
        .map(|w| String::from_utf8_lossy(w).into_owned())
        .collect();
    let line = words.join(" ");
    match line.char_indices().nth(80) {
        Some((at, _)) => format!("{}...", &line[..at]),
        None => line,
    }
}

/// The pid that created the publisher of raw id `publisher_id`.
pub fn pid_of(publisher_id: u128) -> u32 {
    UniqueSystemId::from(publisher_id).pid().value() as u32
}

/// The pids one process has seen publish as the run's, shared by its inboxes: a process
/// that dies right after its first sample on one topic (the plant's timing, sent as it
/// stops) is reaped before that sample is read, but its samples on other topics told
/// already that it was the run's. A live pid is always looked up again, so a reused pid
/// is judged by its new process.
#[derive(Clone, Debug, Default)]
pub struct RunPids(Arc<Mutex<Vec<u32>>>);

impl RunPids {
    fn remember(&self, pid: u32) {
        let mut pids = self.0.lock().unwrap_or_else(|p| p.into_inner());
        if !pids.contains(&pid) {
            pids.push(pid);
        }
    }

    fn knows(&self, pid: u32) -> bool {
        let pids = self.0.lock().unwrap_or_else(|p| p.into_inner());
        pids.contains(&pid)
    }
}

/// An inbox's gate: each publisher's standing, looked up once; the first foreign one
/// kept for the process to report.
#[derive(Debug)]
pub struct Gate {
    admission: Admission,
    run_pids: RunPids,
    known: RefCell<[Option<(u128, Standing)>; KNOWN]>,
    next: Cell<usize>,
    foreign: Cell<Option<u32>>,
}

impl Gate {
    /// A gate of `admission`, sharing what it learns of the run's pids with `run_pids`.
    pub fn new(admission: Admission, run_pids: RunPids) -> Self {
        Self {
            admission,
            run_pids,
            known: RefCell::new([None; KNOWN]),
            next: Cell::new(0),
            foreign: Cell::new(None),
        }
    }

    /// Whether a sample of publisher `publisher_id` is delivered.
    pub fn admits(&self, publisher_id: u128) -> bool {
        if self.admission.supervisor.is_none() {
            return true;
        }
        let cached = self
            .known
            .borrow()
            .iter()
            .flatten()
            .find(|(id, _)| *id == publisher_id)
            .map(|(_, s)| *s);
        let standing = cached.unwrap_or_else(|| {
            let pid = pid_of(publisher_id);
            let s = self.standing(pid);
            if s == Standing::Foreign {
                self.foreign.set(Some(pid));
            }
            let i = self.next.get();
            self.known.borrow_mut()[i] = Some((publisher_id, s));
            self.next.set((i + 1) % KNOWN);
            s
        });
        standing == Standing::Run
    }

    /// A new publisher's standing: a gone process that published as the run's before
    /// (its own samples excepted) is still the run's.
    fn standing(&self, pid: u32) -> Standing {
        match self.admission.standing(pid, parent_of) {
            Standing::Run => {
                self.run_pids.remember(pid);
                Standing::Run
            }
            Standing::Gone if self.admission.except != Some(pid) && self.run_pids.knows(pid) => {
                Standing::Run
            }
            s => s,
        }
    }

    /// The pid of a foreign publisher seen since the last call, once per publisher.
    pub fn take_foreign(&self) -> Option<u32> {
        self.foreign.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_supervisor_and_its_children_are_the_run_everyone_else_is_foreign() {
        let a = Admission::run_of(100);
        let parent = |pid| match pid {
            101 | 102 => Some(100),
            200 => Some(1),
            _ => None,
        };
        assert_eq!(a.standing(100, parent), Standing::Run, "the supervisor");
        assert_eq!(a.standing(101, parent), Standing::Run, "a child");
        assert_eq!(a.standing(200, parent), Standing::Foreign);
        assert_eq!(a.standing(300, parent), Standing::Gone);
        assert_eq!(Admission::ANYONE.standing(200, parent), Standing::Run);
        let bridge = a.excluding(102);
        assert_eq!(
            bridge.standing(102, parent),
            Standing::Gone,
            "its own samples"
        );
        assert_eq!(bridge.standing(101, parent), Standing::Run);
    }

    #[test]
    fn this_process_is_its_parents_child_and_pid_1_is_no_ones() {
        let me = std::process::id();
        assert_eq!(parent_of(me), Some(std::os::unix::process::parent_id()));
        assert_eq!(parent_of(1), Some(0));
        assert_eq!(parent_of(u32::MAX), None);
    }

    /// A new publisher id as iceoryx2 makes them, with the pid `pid`.
    fn id_of(pid: u32) -> u128 {
        let raw = UniqueSystemId::new().unwrap().value();
        assert_eq!(pid_of(raw), std::process::id(), "the pid is in the id");
        // The pid's field (the third u32): replaced.
        let id = raw & !(u128::from(u32::MAX) << 64) | u128::from(pid) << 64;
        assert_eq!(pid_of(id), pid);
        id
    }

    #[test]
    fn a_gate_remembers_standings_and_reports_a_foreign_publisher_once() {
        // This process (a child of our parent) and pid 1 (alive, not a child of our
        // parent).
        let gate = Gate::new(
            Admission::run_of(std::os::unix::process::parent_id()),
            RunPids::default(),
        );
        let me = id_of(std::process::id());
        assert!(gate.admits(me) && gate.admits(me));
        assert_eq!(gate.take_foreign(), None);
        let init = id_of(1);
        assert!(!gate.admits(init));
        assert!(!gate.admits(init));
        assert_eq!(gate.take_foreign(), Some(1));
        assert_eq!(gate.take_foreign(), None, "once");
    }

    #[test]
    fn a_reaped_child_s_first_sample_on_another_topic_is_still_the_run_s() {
        let me = std::process::id();
        let mut child = std::process::Command::new("sleep")
            .arg("30")
            .spawn()
            .unwrap();
        let pid = child.id();
        let run_pids = RunPids::default();
        let state = Gate::new(Admission::run_of(me), run_pids.clone());
        assert!(state.admits(id_of(pid)), "alive: the run's");
        child.kill().unwrap();
        child.wait().unwrap();
        let timing = Gate::new(Admission::run_of(me), run_pids.clone());
        assert!(timing.admits(id_of(pid)), "reaped, but known as the run's");
        let other = Gate::new(Admission::run_of(me), RunPids::default());
        assert!(!other.admits(id_of(pid)), "reaped and never seen: dropped");
        let own = Gate::new(Admission::run_of(me).excluding(pid), run_pids);
        assert!(!own.admits(id_of(pid)), "excluded stays excluded");
        assert_eq!(other.take_foreign(), None, "a gone process is not reported");
    }
}
