//! A run's own shared memory. The supervisor makes a mount namespace with a private tmpfs
//! on `/dev/shm` and on the iceoryx2 roots, so no process outside the run sees its
//! services: a same-user client can neither take their publisher and subscriber slots nor
//! read them, and nothing of the run outlives it (the tmpfs goes with its last process).
//! The run's children inherit the namespace; observers join it ([`Namespace::join`]).
//! Without CAP_SYS_ADMIN the mount namespace sits in a user namespace that maps the user
//! to itself.

use std::ffi::CString;
use std::fs::File;
use std::io;
use std::os::fd::AsRawFd;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// The namespaces of a run: those of its supervisor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Namespace {
    /// The supervisor's pid (`/proc/<pid>/ns/`).
    pub pid: u32,
    /// Whether the mount namespace sits in a user namespace of its own (the supervisor had
    /// no CAP_SYS_ADMIN): joining it joins that first.
    pub user: bool,
}

/// A namespace that could not be made or joined.
#[derive(Debug, thiserror::Error)]
pub enum NamespaceError {
    /// A step of making the run's namespace.
    #[error("making the run's own shared memory (a mount namespace): {step}")]
    Enter {
        /// What failed (`unshare`, `mount tmpfs on /dev/shm`...).
        step: String,
        /// The system's error.
        #[source]
        source: io::Error,
    },
    /// The supervisor's namespace is not there: the run has ended.
    #[error("the run has ended: its supervisor (pid {pid}) is gone ({path})")]
    Gone {
        /// The supervisor's pid.
        pid: u32,
        /// The namespace file.
        path: PathBuf,
        /// The system's error.
        #[source]
        source: io::Error,
    },
    /// A step of joining.
    #[error("joining the run's namespace ({step} of pid {pid})")]
    Join {
        /// What failed.
        step: &'static str,
        /// The supervisor's pid.
        pid: u32,
        /// The system's error.
        #[source]
        source: io::Error,
    },
}

impl Namespace {
    /// Moves this process into a new mount namespace (in a new user namespace if it may
    /// not make one directly) and mounts a private tmpfs on each of `mounts` (each must
    /// exist). Call before any thread starts: a user namespace takes only a single-threaded
    /// process.
    pub fn enter(mounts: &[&Path]) -> Result<Self, NamespaceError> {
        let (uid, gid) = ids();
        let user = if unshare(libc::CLONE_NEWNS).is_ok() {
            false
        } else {
            unshare(libc::CLONE_NEWUSER | libc::CLONE_NEWNS).map_err(step("unshare"))?;
            map_ids(uid, gid)?;
            true
        };
        // Private first: otherwise the tmpfs mounts propagate back to the host's namespace.
        mount(None, Path::new("/"), None, libc::MS_REC | libc::MS_PRIVATE)
            .map_err(step("making / private"))?;
        for path in mounts {
            mount(
                Some("tmpfs"),
                path,
                Some("mode=1777"),
                libc::MS_NOSUID | libc::MS_NODEV,
            )
            .map_err(step(&format!("mount tmpfs on {}", path.display())))?;
        }
        Ok(Self {
            pid: std::process::id(),
            user,
        })
    }

    /// Whether [`Namespace::enter`] would succeed here, tried in a short-lived child.
    pub fn permitted(mounts: &[&Path]) -> Result<(), NamespaceError> {
        // SAFETY: fork in the single-threaded caller; the child only enters, then _exit.
        let pid = unsafe { libc::fork() };
        if pid < 0 {
            return Err(step("fork")(io::Error::last_os_error()));
        }
        if pid == 0 {
            // The exit status carries the failing step's errno (1 to 255).
            let code = match Self::enter(mounts) {
                Ok(_) => 0,
                Err(NamespaceError::Enter { source, .. }) => {
                    source.raw_os_error().unwrap_or(255).clamp(1, 255)
                }
                Err(_) => 255,
            };
            // SAFETY: _exit ends the forked child without running the parent's destructors.
            unsafe { libc::_exit(code) };
        }
        let mut status = 0;
        // SAFETY: waits for the child forked above; `status` is a valid out pointer.
        if unsafe { libc::waitpid(pid, &mut status, 0) } != pid {
            return Err(step("waitpid")(io::Error::last_os_error()));
        }
        // The child's error, once more in this process, would leave it half-moved.
        match (libc::WIFEXITED(status), libc::WEXITSTATUS(status)) {
            (true, 0) => Ok(()),
            (true, errno) => Err(step("a trial in a child process")(
                io::Error::from_raw_os_error(errno),
            )),
            _ => Err(step("a trial in a child process")(io::Error::other(
                "the trial died",
            ))),
        }
    }

    /// Moves this process into the run's namespaces (nothing when it is already there:
    /// a child of the run). Single-threaded callers only (the kernel refuses others). The
    /// working directory is kept.
    pub fn join(&self) -> Result<(), NamespaceError> {
        let mnt = self.open("mnt")?;
        if same_as_mine(&mnt, "mnt") {
            return Ok(());
        }
        let cwd = std::env::current_dir().ok();
        if self.user {
            let user = self.open("user")?;
            setns(&user, libc::CLONE_NEWUSER).map_err(self.join_step("setns user"))?;
        }
        setns(&mnt, libc::CLONE_NEWNS).map_err(self.join_step("setns mnt"))?;
        restore(cwd);
        Ok(())
    }

    /// Moves only the calling thread into the run's mount namespace, for a multi-threaded
    /// client (a Rust test); not possible when the run has a user namespace of its own.
    pub fn join_this_thread(&self) -> Result<(), NamespaceError> {
        if self.user {
            return Err(self.join_step("a thread joining a user namespace")(
                io::Error::from(io::ErrorKind::Unsupported),
            ));
        }
        let mnt = self.open("mnt")?;
        if same_as_mine(&mnt, "mnt") {
            return Ok(());
        }
        let cwd = std::env::current_dir().ok();
        unshare(libc::CLONE_FS).map_err(self.join_step("unshare fs"))?;
        setns(&mnt, libc::CLONE_NEWNS).map_err(self.join_step("setns mnt"))?;
        restore(cwd);
        Ok(())
    }

    fn open(&self, kind: &str) -> Result<File, NamespaceError> {
        let path = PathBuf::from(format!("/proc/{}/ns/{kind}", self.pid));
        File::open(&path).map_err(|source| match source.kind() {
            io::ErrorKind::NotFound => NamespaceError::Gone {
                pid: self.pid,
                path,
                source,
            },
            _ => self.join_step("opening its namespace")(source),
        })
    }

    fn join_step(&self, step: &'static str) -> impl Fn(io::Error) -> NamespaceError {
        let pid = self.pid;
        move |source| NamespaceError::Join { step, pid, source }
    }
}

fn step(what: &str) -> impl Fn(io::Error) -> NamespaceError + '_ {
    move |source| NamespaceError::Enter {
        step: what.to_string(),
        source,
    }
}

fn ids() -> (u32, u32) {
    // SAFETY: getuid and getgid cannot fail.
    unsafe { (libc::getuid(), libc::getgid()) }
}

/// Maps the user and group to themselves in a new user namespace.
fn map_ids(uid: u32, gid: u32) -> Result<(), NamespaceError> {
    std::fs::write("/proc/self/uid_map", format!("{uid} {uid} 1"))
        .map_err(step("writing uid_map"))?;
    // An unprivileged gid_map needs setgroups denied first.
    std::fs::write("/proc/self/setgroups", "deny").map_err(step("writing setgroups"))?;
    std::fs::write("/proc/self/gid_map", format!("{gid} {gid} 1")).map_err(step("writing gid_map"))
}

fn same_as_mine(ns: &File, kind: &str) -> bool {
    let mine = std::fs::metadata(format!("/proc/self/ns/{kind}"));
    match (mine, ns.metadata()) {
        (Ok(a), Ok(b)) => a.ino() == b.ino() && a.dev() == b.dev(),
        _ => false,
    }
}

/// setns changes the working directory to the namespace's root: back to the same path.
fn restore(cwd: Option<PathBuf>) {
    if let Some(cwd) = cwd {
        let _ = std::env::set_current_dir(cwd);
    }
}

fn unshare(flags: libc::c_int) -> io::Result<()> {
    // SAFETY: unshare takes only flags.
    if unsafe { libc::unshare(flags) } == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

fn setns(ns: &File, kind: libc::c_int) -> io::Result<()> {
    // SAFETY: `ns` is an open namespace file for the duration of the call.
    if unsafe { libc::setns(ns.as_raw_fd(), kind) } == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

fn mount(
    source: Option<&str>,
    target: &Path,
    data: Option<&str>,
    flags: libc::c_ulong,
) -> io::Result<()> {
    let c = |s: &str| CString::new(s).map_err(|_| io::Error::from(io::ErrorKind::InvalidInput));
    let source = source.map(c).transpose()?;
    let target = CString::new(target.as_os_str().as_bytes())
        .map_err(|_| io::Error::from(io::ErrorKind::InvalidInput))?;
    let data = data.map(c).transpose()?;
    let ptr = |s: &Option<CString>| s.as_ref().map_or(std::ptr::null(), |s| s.as_ptr());
    // The file system type is the source's name (`tmpfs`), or none for a change of flags.
    // SAFETY: every pointer is null or a NUL-terminated string that outlives the call.
    let r = unsafe {
        libc::mount(
            ptr(&source),
            target.as_ptr(),
            ptr(&source),
            flags,
            ptr(&data).cast(),
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_process_is_already_in_its_own_namespace() {
        let me = Namespace {
            pid: std::process::id(),
            user: false,
        };
        // Joining one's own namespace is nothing to do, even multi-threaded.
        me.join().unwrap();
        me.join_this_thread().unwrap();
    }

    #[test]
    fn the_namespace_of_a_gone_process_says_the_run_has_ended() {
        let mut gone = std::process::Command::new("true").spawn().unwrap();
        gone.wait().unwrap();
        let ns = Namespace {
            pid: gone.id(),
            user: false,
        };
        let err = ns.join().unwrap_err();
        assert!(matches!(err, NamespaceError::Gone { pid, .. } if pid == gone.id()));
        assert!(err.to_string().contains("the run has ended"), "{err}");
    }
}
