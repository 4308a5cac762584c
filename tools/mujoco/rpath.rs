//! Build script of the packages whose binaries may link MuJoCo (the `tandem` CLI,
//! tandem-plant, and the packages whose tests link the plant): the fetched library's
//! directory in the binaries' rpath, so that they run with no environment set by hand,
//! whatever CARGO_TARGET_DIR is. Without `--features mujoco` nothing links MuJoCo and the
//! entry is never used (a missing directory is skipped by the loader).

use std::path::PathBuf;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let dir = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            // Outside the workspace's cargo config: the workspace is the ancestor with
            // tools/mujoco in it.
            let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap());
            let root = manifest
                .ancestors()
                .find(|d| d.join("tools/mujoco/fetch.sh").is_file())
                .unwrap_or(&manifest)
                .to_path_buf();
            root.join("tools/mujoco/dist/lib")
        });
    // The packages with the feature say what to do when the library is not there (mujoco-rs's
    // own build script fails too, naming its environment variable).
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_some()
        && !dir.join("libmujoco.so.3.17.0").is_file()
    {
        panic!(
            "--features mujoco: MuJoCo 3.17.0 is not in {}: run tools/mujoco/fetch.sh first",
            dir.display()
        );
    }
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
    }
}
