//! The vendored Panda model (`robots/models/panda_description`, example-robot-data 6.0.0,
//! Apache-2.0): one copy for the MuJoCo plant (which reads it from disk) and the live view
//! (which serves it, built into the binary).

/// The model's directory: `urdf/panda.urdf`, `meshes/collision/*.stl`, `LICENSE`.
pub const PANDA_MODEL_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/panda_description");

/// The URDF's text, unchanged.
pub const PANDA_URDF: &str = include_str!("../models/panda_description/urdf/panda.urdf");

/// The package prefix the URDF's mesh paths start with (`package://` + this).
pub const PANDA_URDF_PACKAGE: &str = "example-robot-data/robots/panda_description";

macro_rules! meshes {
    ($($name:literal),*) => {
        &[$(($name, include_bytes!(concat!("../models/panda_description/meshes/collision/", $name)))),*]
    };
}

/// The collision meshes, by file name.
pub const PANDA_MESHES: &[(&str, &[u8])] = meshes!(
    "finger.stl",
    "hand.stl",
    "link0.stl",
    "link1.stl",
    "link2.stl",
    "link3.stl",
    "link4.stl",
    "link5.stl",
    "link6.stl",
    "link7.stl"
);
