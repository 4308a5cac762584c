//! Which run this is (its iceoryx2 prefix and root), and the housekeeping of what runs
//! leave in `/dev/shm`: a killed run never blocks or litters the next.

use std::path::{Path as StdPath, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::prelude::*;

use crate::limits::Limits;

/// A run prefix, root or node name that iceoryx2 does not accept.
#[derive(Debug, thiserror::Error)]
#[error("`{name}` is not a valid iceoryx2 {what}")]
pub struct NameError {
    /// What the string is (`run prefix`, `run root`, `node name`).
    pub what: &'static str,
    /// The string as given.
    pub name: String,
    /// iceoryx2's error.
    #[source]
    pub source: SemanticStringError,
}

/// Which run this is: the iceoryx2 prefix (in `/dev/shm`) and root directory.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Run {
    /// Short, unique: `tdm<supervisor pid>x<counter>_`.
    pub prefix: String,
    /// iceoryx2 root for this run's service and node files.
    pub root: PathBuf,
    /// The ports and nodes its services have room for: the supervisor creates them with
    /// the run's own ([`Run::with_limits`]), everyone else opens with the floor.
    pub limits: Limits,
}

impl Run {
    /// A run with `prefix`, its iceoryx2 files under `root`.
    pub fn new(prefix: impl Into<String>, root: impl Into<PathBuf>) -> Self {
        let mut root = root.into();
        if !root.as_os_str().to_string_lossy().ends_with('/') {
            root = PathBuf::from(format!("{}/", root.display()));
        }
        Self {
            prefix: prefix.into(),
            root,
            limits: Limits::FLOOR,
        }
    }

    /// This run with services created for `limits`.
    pub fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
        self
    }

    /// A fresh prefix for a run started by this process.
    pub fn fresh_prefix() -> String {
        use std::sync::atomic::{AtomicU32, Ordering};
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        format!(
            "tdm{}x{}_",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        )
    }

    /// The iceoryx2 config of this run.
    pub fn config(&self) -> Result<Config, NameError> {
        let mut config = Config::default();
        config.global.prefix =
            FileName::new(self.prefix.as_bytes()).map_err(|source| NameError {
                what: "run prefix",
                name: self.prefix.clone(),
                source,
            })?;
        let root = self.root.to_string_lossy().into_owned();
        let path = Path::new(root.as_bytes()).map_err(|source| NameError {
            what: "run root",
            name: root.clone(),
            source,
        })?;
        config.global.set_root_path(&path);
        Ok(config)
    }

    /// Removes what is left of this run in `/dev/shm` and its root directory. Call when no
    /// process of the run is alive.
    pub fn remove_files(&self) -> std::io::Result<usize> {
        let mut removed = 0;
        for entry in std::fs::read_dir("/dev/shm")? {
            let entry = entry?;
            if entry
                .file_name()
                .to_string_lossy()
                .starts_with(&self.prefix)
            {
                std::fs::remove_file(entry.path())?;
                removed += 1;
            }
        }
        if self.root.exists() {
            std::fs::remove_dir_all(&self.root)?;
        }
        Ok(removed)
    }

    /// Files of this run still in `/dev/shm`.
    pub fn shm_files(&self) -> Vec<String> {
        shm_files_with_prefix(&self.prefix)
    }
}

/// Files in `/dev/shm` whose name starts with `prefix`.
pub fn shm_files_with_prefix(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

/// The run prefix (`tdm<pid>x<n>_`) a `/dev/shm` file or root directory name starts with,
/// and the pid of the supervisor that made it.
pub fn run_prefix_of(name: &str) -> Option<(&str, u32)> {
    let rest = name.strip_prefix("tdm")?;
    let (pid, rest) = rest.split_once('x')?;
    let (counter, _) = rest.split_once('_')?;
    let all_digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !all_digits(pid) || !all_digits(counter) {
        return None;
    }
    let len = 3 + pid.len() + 1 + counter.len() + 1;
    Some((&name[..len], pid.parse().ok()?))
}

/// Removes what runs whose supervisor is gone left in `/dev/shm` and in `roots` (where
/// run roots are made: `roots/<prefix>/`), so that a killed run never blocks or litters
/// the next. A run some process of which still lives (an iceoryx2 node alive) is left
/// alone. The dead nodes' resources are removed through iceoryx2 first (their ports leave
/// the services, services without owners go), then whatever is left. Returns how many
/// `/dev/shm` files went.
pub fn remove_stale_runs(roots: &StdPath) -> usize {
    let mut prefixes = std::collections::BTreeSet::new();
    for dir in [StdPath::new("/dev/shm"), roots] {
        let Ok(entries) = std::fs::read_dir(dir) else {
            continue;
        };
        for entry in entries.filter_map(|e| e.ok()) {
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some((prefix, pid)) = run_prefix_of(&name) {
                if !StdPath::new(&format!("/proc/{pid}")).exists() {
                    prefixes.insert(prefix.to_string());
                }
            }
        }
    }
    let mut removed = 0;
    for prefix in prefixes {
        let run = Run::new(prefix.clone(), roots.join(&prefix));
        let before = run.shm_files().len();
        if run.remove_dead_nodes() && run.remove_files().is_ok() {
            removed += before;
        }
    }
    removed
}

impl Run {
    /// Removes the resources of the run's dead iceoryx2 nodes; false (nothing removed)
    /// when a node of the run is alive, or cannot be told apart from a live one.
    fn remove_dead_nodes(&self) -> bool {
        if !self.root.exists() {
            return true; // no node files: nothing for iceoryx2 to clean
        }
        let Ok(config) = self.config() else {
            return false;
        };
        let mut dead = Vec::new();
        let mut alive = false;
        let listed = Node::<ipc::Service>::list(&config, |state| {
            match state {
                NodeState::Dead(node) => dead.push(node),
                // Half-made (killed while it was created): nobody owns it.
                NodeState::Undefined(_) => {}
                NodeState::Alive(_) | NodeState::Inaccessible(_) => alive = true,
            }
            CallbackProgression::Continue
        });
        if listed.is_err() || alive {
            return false;
        }
        for node in dead {
            // Already removed by another cleaner, or not permitted: the files go below.
            let _ = node.try_remove_stale_resources();
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Bus;
    use tandem_messages::Role;

    #[test]
    fn run_prefixes_are_read_from_file_and_directory_names() {
        assert_eq!(
            run_prefix_of("tdm9889x0_1980704245276496712131758008053.event"),
            Some(("tdm9889x0_", 9889))
        );
        assert_eq!(run_prefix_of("tdm12x3_"), Some(("tdm12x3_", 12)));
        for other in ["tdmx0_", "tdm12x_", "tdm12x3", "tdm1a2x3_", "iox2_x", "tdm"] {
            assert_eq!(run_prefix_of(other), None, "{other}");
        }
    }

    #[test]
    fn a_run_with_a_live_process_is_not_stale_even_when_its_supervisor_is_gone() {
        // A pid that is gone: a child that ran and was reaped.
        let mut gone = std::process::Command::new("true").spawn().unwrap();
        gone.wait().unwrap();
        let prefix = format!("tdm{}x0_", gone.id());
        let roots = std::env::temp_dir().join(format!("tandem-stale-{}", std::process::id()));
        let run = Run::new(prefix.clone(), roots.join(&prefix));
        let bus = Bus::join(&run, &Role::Plant).unwrap();
        let services = bus.create_all(&[Role::Plant]).unwrap();
        let files = run.shm_files();
        assert!(!files.is_empty());
        assert_eq!(remove_stale_runs(&roots), 0);
        assert_eq!(run.shm_files(), files, "a live node's run is left alone");
        assert!(run.root.exists());
        drop((services, bus));
        remove_stale_runs(&roots);
        assert!(run.shm_files().is_empty());
        assert!(!run.root.exists());
        let _ = std::fs::remove_dir_all(&roots);
    }
}
