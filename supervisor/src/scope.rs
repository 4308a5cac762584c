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
    let shm = Path::new("/dev/shm");
    if scope == BusScope::Shared {
        return Ok(None);
    }
    for mount in [shm, roots] {
        if run_dir.starts_with(mount) {
            return Err(ConfigError {
                file: "--run-dir".into(),
                line: 0,
                column: 0,
                key: run_dir.display().to_string(),
                message: format!(
                    "below {}, which the run mounts privately (its files would vanish \
                     with the run): expected another directory, or --bus shared",
                    mount.display()
                ),
            }
            .into());
        }
    }
    let mounts = [shm, roots];
    if scope == BusScope::Auto {
        if let Err(e) = Namespace::permitted(&mounts) {
            eprintln!(
                "[supervisor] warning: the run shares the host's /dev/shm (any process of \
                 this user can open its services): {e}; see docs/RELIABILITY.md"
            );
            return Ok(None);
        }
    }
    Ok(Some(Namespace::enter(&mounts)?))
}
