//! Helpers of the tests that run the stack as processes.

#![allow(dead_code)] // each test binary uses a part

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde_json::Value;

/// Path of a shipped config.
pub fn config(name: &str) -> String {
    format!("{}/configs/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

/// A fresh run directory for test `suite`/`name` of this process.
pub fn run_dir(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tandem-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `tandem launch CONFIG --run-dir DIR extra...`, output piped.
pub fn launch(config_name: &str, dir: &Path, extra: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tandem"));
    cmd.arg("launch")
        .arg(config(config_name))
        .arg("--run-dir")
        .arg(dir)
        .args(extra);
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd
}

/// The run's summary.json.
pub fn summary(dir: &Path) -> Value {
    let path = dir.join("summary.json");
    serde_json::from_str(
        &std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap()
}

/// Files of runs started by `pid` still in /dev/shm.
pub fn shm_of(pid: u32) -> Vec<String> {
    tandem_messages::bus::shm_files_with_prefix(&format!("tdm{pid}x"))
}
