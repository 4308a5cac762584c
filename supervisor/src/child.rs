//! One child process: spawned with piped output that is forwarded line by line with its
//! name in front, stopped with SIGTERM (then SIGKILL), and reaped.
//!
//! Every child is tied to the supervisor's life: the kernel signals it the moment the
//! supervisor dies, however it dies ([`parent_death_signal`]), and it stops in order.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use tandem_messages::Role;

use crate::usage::LifeUsage;

/// User plus system CPU time (s) in a `/proc/<pid>/stat` line (fields 14 and 15, after
/// the command name, which may hold spaces and parentheses).
fn cpu_seconds(stat: &str) -> Option<f64> {
    let rest = &stat[stat.rfind(')')? + 1..];
    let mut fields = rest.split_whitespace().skip(11);
    let utime: u64 = fields.next()?.parse().ok()?;
    let stime: u64 = fields.next()?.parse().ok()?;
    // SAFETY: sysconf only reads a constant of the system.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1);
    Some((utime + stime) as f64 / hz as f64)
}

/// A child process of the run, with what it takes to start it again.
pub struct Child {
    role: Role,
    name: String,
    child: std::process::Child,
    last_line: Arc<Mutex<String>>,
    exit: Option<std::process::ExitStatus>,
    /// What its life used in all, read while it was a zombie (before it was reaped).
    final_usage: Option<LifeUsage>,
    restarts: u32,
    launch: Launch,
}

/// How to start the process again.
#[derive(Clone)]
struct Launch {
    role: Role,
    exe: std::path::PathBuf,
    argv: Vec<String>,
    bar: indicatif::ProgressBar,
    run_dir: std::path::PathBuf,
}

impl Child {
    /// Starts `exe argv...` as `role`; its stdout and stderr go to our stderr (and to
    /// `<run_dir>/<role>.log`), prefixed `[role]`.
    pub fn spawn(
        role: &Role,
        exe: &Path,
        argv: &[String],
        bar: indicatif::ProgressBar,
        run_dir: &Path,
    ) -> Result<Self> {
        let launch = Launch {
            role: role.clone(),
            exe: exe.to_path_buf(),
            argv: argv.to_vec(),
            bar,
            run_dir: run_dir.to_path_buf(),
        };
        let name = role.to_string();
        let last_line = Arc::new(Mutex::new(String::new()));
        let child = Self::start(&name, &launch, &last_line)?;
        Ok(Self {
            role: role.clone(),
            name,
            child,
            last_line,
            exit: None,
            final_usage: None,
            restarts: 0,
            launch,
        })
    }

    /// Starts it again (after it exited), keeping its name and arguments; `extra` are
    /// added for this start only (the plant's `--resume`).
    pub fn restart(&mut self, extra: &[String]) -> Result<()> {
        let mut launch = self.launch.clone();
        launch.argv.extend(extra.iter().cloned());
        self.child = Self::start(&self.name, &launch, &self.last_line)?;
        self.exit = None;
        self.final_usage = None;
        self.restarts += 1;
        Ok(())
    }

    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// SIGKILL, for fault injection and hangs (reaped later like any exit).
    pub fn kill(&mut self) {
        let _ = self.child.kill();
    }

    /// Sends `signal` (SIGSTOP, SIGCONT) while it runs; never to a reaped pid.
    pub fn signal(&mut self, signal: libc::c_int) {
        if self.exited().is_none() {
            // SAFETY: kill with a pid we own and have not reaped.
            unsafe { libc::kill(self.child.id() as libc::pid_t, signal) };
        }
    }

    fn start(
        name: &str,
        launch: &Launch,
        last_line: &Arc<Mutex<String>>,
    ) -> Result<std::process::Child> {
        let (exe, argv, bar, run_dir) = (
            &launch.exe,
            &launch.argv,
            launch.bar.clone(),
            &launch.run_dir,
        );
        let mut command = Command::new(exe);
        tie_to_parent(&mut command, parent_death_signal(&launch.role));
        let mut child = command
            .args(argv)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("starting {name}"))?;
        // Appended: a restarted process keeps writing the same log.
        let log = Arc::new(Mutex::new(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(run_dir.join(format!("{name}.log")))?,
        ));
        for (stream, keep) in [
            (
                child
                    .stdout
                    .take()
                    .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
                false,
            ),
            (
                child
                    .stderr
                    .take()
                    .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
                true,
            ),
        ] {
            let Some(stream) = stream else { continue };
            let (name, last, bar, log) = (
                name.to_string(),
                Arc::clone(last_line),
                bar.clone(),
                Arc::clone(&log),
            );
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    bar.suspend(|| eprintln!("[{name}] {line}"));
                    if let Ok(mut f) = log.lock() {
                        let _ = writeln!(f, "{line}");
                    }
                    if keep && !line.trim().is_empty() {
                        if let Ok(mut l) = last.lock() {
                            *l = line;
                        }
                    }
                }
            });
        }
        Ok(child)
    }

    /// Its role.
    pub fn role(&self) -> &Role {
        &self.role
    }

    /// Its role's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Its last non-empty line on stderr.
    pub fn last_line(&self) -> String {
        self.last_line.lock().map(|l| l.clone()).unwrap_or_default()
    }

    /// Whether it has exited, without reaping it: a zombie's pid still tells its parent,
    /// so the run's admission still takes its last samples as the run's.
    pub fn exited_unreaped(&self) -> bool {
        if self.exit.is_some() {
            return true;
        }
        // SAFETY: siginfo_t is plain data, all zeros a valid value.
        let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
        // SAFETY: waitid writes `info`, which outlives the call; WNOWAIT leaves the child
        // to be reaped by `exited`.
        let r = unsafe {
            libc::waitid(
                libc::P_PID,
                self.pid() as libc::id_t,
                &mut info,
                libc::WEXITED | libc::WNOHANG | libc::WNOWAIT,
            )
        };
        // SAFETY: waitid sets si_pid when the child exited, and leaves 0 otherwise.
        r == 0 && unsafe { info.si_pid() } != 0
    }

    /// The exit status once it has exited (reaps it: no zombie is left behind).
    pub fn exited(&mut self) -> Option<String> {
        if self.exit.is_none() && self.exited_unreaped() {
            self.reap();
        }
        self.exit.map(|s| s.to_string())
    }

    /// Its exit code (or `-signal` when a signal ended it); 0 while it runs.
    pub fn exit_code(&self) -> i32 {
        use std::os::unix::process::ExitStatusExt;
        self.exit
            .map_or(0, |s| s.code().unwrap_or_else(|| -s.signal().unwrap_or(0)))
    }

    /// How it ended, for the summary.
    pub fn exit_text(&self) -> String {
        self.exit.map_or("running".into(), |s| s.to_string())
    }

    /// Reaps it, once it is a zombie: its CPU time is read first (a zombie's
    /// `/proc/<pid>/stat` still holds its whole life's), so that the work after the last
    /// sample (a crashed life's last moments, a logger's last flush) is counted.
    fn reap(&mut self) {
        self.final_usage = self.live_usage().map(|(_, u)| u);
        self.exit = self.child.wait().ok();
    }

    /// Its pid and what its life has used so far (peak RSS, CPU time), read from /proc
    /// while it runs; once it has exited, its whole life's, if it was read before the
    /// reaping.
    pub fn usage(&self) -> Option<(u32, LifeUsage)> {
        if self.exit.is_some() {
            return self.final_usage.map(|u| (self.child.id(), u));
        }
        self.live_usage()
    }

    fn live_usage(&self) -> Option<(u32, LifeUsage)> {
        let pid = self.child.id();
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
        let peak_rss_kib = status
            .lines()
            .find_map(|l| l.strip_prefix("VmHWM:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .unwrap_or(0);
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        Some((
            pid,
            LifeUsage {
                peak_rss_kib,
                cpu_s: cpu_seconds(&stat).unwrap_or(0.0),
            },
        ))
    }

    /// SIGTERM, wait up to `grace`, then SIGKILL; reaps it either way.
    pub fn stop(&mut self, grace: Duration) {
        if self.exited().is_some() {
            return;
        }
        // SAFETY: kill with a pid we own and have not reaped yet.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let until = Instant::now() + grace;
        while Instant::now() < until {
            if self.exited().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = self.child.kill();
        self.wait_zombie();
        self.reap();
    }

    /// Blocks until it has exited, leaving it to be reaped.
    fn wait_zombie(&self) {
        // SAFETY: as in `exited_unreaped`, without WNOHANG: waits for the exit.
        let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
        // SAFETY: `info` outlives the call; WNOWAIT leaves the child unreaped.
        unsafe {
            libc::waitid(
                libc::P_PID,
                self.pid() as libc::id_t,
                &mut info,
                libc::WEXITED | libc::WNOWAIT,
            )
        };
    }
}

/// The signal a child of `role` gets when the supervisor dies: the ordered stop every
/// process makes on SIGTERM, except the logger's, which records until the plant's last
/// state (its shutdown event) has come, and then finishes the file.
pub fn parent_death_signal(role: &Role) -> libc::c_int {
    match role {
        Role::Logger => tandem_runtime::rt::PARENT_DIED_LINGER,
        _ => tandem_runtime::rt::PARENT_DIED,
    }
}

/// Has the kernel send `signal` to the child when this process dies (`PR_SET_PDEATHSIG`).
/// The kernel ties it to the thread that forks, so children are spawned by the main
/// thread only (the supervisor's loop). A supervisor that died between the fork and the
/// `prctl` is caught by comparing the parent pid: the child then never runs.
fn tie_to_parent(command: &mut Command, signal: libc::c_int) {
    use std::os::unix::process::CommandExt;
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: the closure runs in the forked child before exec and only calls prctl and
    // getppid, both async-signal-safe; it allocates nothing (the error is a constant kind).
    unsafe {
        command.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, signal as libc::c_ulong) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != parent {
                return Err(std::io::ErrorKind::BrokenPipe.into());
            }
            Ok(())
        });
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        self.stop(Duration::from_millis(500));
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_cpu_time_is_read_after_a_command_name_with_spaces() {
        // SAFETY: sysconf only reads a constant of the system.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
        let stat = "42 (a b) c) S 1 42 42 0 -1 4194560 100 0 0 0 250 50 0 0 20 0 1 0";
        assert_eq!(super::cpu_seconds(stat), Some(300.0 / hz));
        assert_eq!(super::cpu_seconds("garbage"), None);
    }

    use super::*;

    #[test]
    fn an_exited_childs_whole_cpu_time_is_read_before_it_is_reaped() {
        let dir = std::env::temp_dir().join(format!("tandem-child-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Busy for a few hundred ms of CPU, then gone before any sample of it ran.
        let argv = ["-c", "i=0; while [ $i -lt 300000 ]; do i=$((i+1)); done"].map(String::from);
        let hidden = indicatif::ProgressBar::hidden();
        let mut c = Child::spawn(&Role::Plant, Path::new("/bin/sh"), &argv, hidden, &dir).unwrap();
        while c.exited().is_none() {
            std::thread::sleep(Duration::from_millis(10));
        }
        let (pid, life) = c.usage().expect("the life's use, read as a zombie");
        assert_eq!(pid, c.pid());
        assert!(life.cpu_s > 0.0, "{life:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_logger_lingers_on_the_supervisors_death_and_the_others_stop() {
        assert_eq!(parent_death_signal(&Role::Logger), libc::SIGHUP);
        for r in [Role::Plant, Role::Coordinator, Role::controller("left")] {
            assert_eq!(parent_death_signal(&r), libc::SIGTERM, "{r}");
        }
    }
}
