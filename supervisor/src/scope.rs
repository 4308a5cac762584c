//! `--bus`: whether the run gets its own shared memory (a mount namespace with a private
//! tmpfs on /dev/shm and on the iceoryx2 roots), decided before any thread starts.

use std::path::Path;

use anyhow::Result;
use tandem_bus::Namespace;
use tandem_missions::ConfigError;

use crate::args::BusScope;

/// Makes the run's namespace as `scope` says; `None`: the run shares the host's /dev/shm.
/// The run directory must not be below a private mount (its files would vanish with it).
pub fn enter(scope: BusScope, roots: &Path, run_dir: &Path) -> Result<Option<Namespace>> {
    if scope == BusScope::Shared {
        return Ok(None);
    }
    let mounts = [Path::new("/dev/shm"), roots];
    outside_of(run_dir, &mounts)?;
    if scope == BusScope::Auto {
        if let Err(e) = Namespace::permitted(&mounts) {
            eprintln!(
                "[supervisor] warning: the run shares the host's /dev/shm (any process of \
                 this user can open its services): {e}: {}; see docs/RELIABILITY.md",
                std::error::Error::source(&e).map_or(String::new(), |s| s.to_string())
            );
            return Ok(None);
        }
    }
    Ok(Some(Namespace::enter(&mounts)?))
}

/// `run_dir` is not below any of the private `mounts`, or the error naming `--run-dir`.
fn outside_of(run_dir: &Path, mounts: &[&Path]) -> Result<(), ConfigError> {
    match mounts.iter().find(|m| run_dir.starts_with(m)) {
        None => Ok(()),
        Some(mount) => Err(ConfigError {
            file: "--run-dir".into(),
            line: 0,
            column: 0,
            key: run_dir.display().to_string(),
            message: format!(
                "below {}, which the run mounts privately (its files would vanish with the \
                 run): expected another directory, or --bus shared",
                mount.display()
            ),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_directory_below_a_private_mount_is_refused() {
        let mounts = [Path::new("/dev/shm"), Path::new("/tmp/tandem")];
        assert!(outside_of(Path::new("/work/runs/x"), &mounts).is_ok());
        // A sibling whose name starts the same is not below it.
        assert!(outside_of(Path::new("/tmp/tandem-runs/x"), &mounts).is_ok());
        let e = outside_of(Path::new("/tmp/tandem/x"), &mounts).unwrap_err();
        assert_eq!(
            (e.file.as_str(), e.key.as_str()),
            ("--run-dir", "/tmp/tandem/x")
        );
        assert!(e.message.starts_with("below /tmp/tandem,"), "{}", e.message);
        assert!(outside_of(Path::new("/dev/shm/r"), &mounts).is_err());
    }
}
