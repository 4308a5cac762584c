//! The files the view serves on a client's fetch-asset: the vendored Panda URDF (one per
//! robot, its links named after the robot) and its meshes. They are built into the binary,
//! so the view serves them from anywhere and nothing else: a URI outside them is refused.

use tandem_missions::{Mission, RobotModel};
use tandem_robots::model::{PANDA_MESHES as MESHES, PANDA_URDF};

/// The URI prefix of the Panda's model files (`.../meshes/collision/link3.stl`).
pub const PANDA_URDF_DIR: &str = "package://tandem/panda_description/";

/// The URI prefix of a run's robot models: `package://tandem/robots/left.urdf`.
pub const ROBOTS_DIR: &str = "package://tandem/robots/";

/// Where the vendored URDF points its meshes.
const UPSTREAM: &str = "package://example-robot-data/robots/panda_description/";

/// Why an asset was not served.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum AssetError {
    /// The URI leaves the assets (`..`, an absolute path, another scheme or package).
    #[error("{0}: outside the view's assets ({PANDA_URDF_DIR}..., {ROBOTS_DIR}<panda>.urdf)")]
    Outside(String),
    /// Inside the assets but no file of them.
    #[error("{0}: no such asset")]
    Missing(String),
    /// A robot model of a robot that is no Panda of the run.
    #[error("{uri}: the run has no Panda named {robot:?}")]
    NoSuchRobot {
        /// The URI asked for.
        uri: String,
        /// The robot it names.
        robot: String,
    },
}

/// The assets of one run: its Pandas' names.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Assets {
    pandas: Vec<String>,
}

impl Assets {
    /// The assets of `mission`'s run.
    pub fn of(mission: &Mission) -> Self {
        Self {
            pandas: mission
                .robots
                .iter()
                .filter(|r| matches!(r.model, RobotModel::Panda(_)))
                .map(|r| r.name.clone())
                .collect(),
        }
    }

    /// The bytes of `uri`.
    pub fn fetch(&self, uri: &str) -> Result<Vec<u8>, AssetError> {
        let outside = || AssetError::Outside(uri.to_string());
        if uri.split('/').any(|part| part == ".." || part == ".") || uri.contains('\\') {
            return Err(outside());
        }
        if let Some(file) = uri.strip_prefix(PANDA_URDF_DIR) {
            let mesh = file.strip_prefix("meshes/collision/").ok_or_else(outside)?;
            return MESHES
                .iter()
                .find(|(name, _)| *name == mesh)
                .map(|(_, bytes)| bytes.to_vec())
                .ok_or_else(|| AssetError::Missing(uri.to_string()));
        }
        let robot = uri
            .strip_prefix(ROBOTS_DIR)
            .and_then(|f| f.strip_suffix(".urdf"))
            .ok_or_else(outside)?;
        if !self.pandas.iter().any(|p| p == robot) {
            return Err(AssetError::NoSuchRobot {
                uri: uri.to_string(),
                robot: robot.to_string(),
            });
        }
        Ok(panda_urdf(robot).into_bytes())
    }
}

/// The vendored URDF for robot `name`: the robot, its links and joints named
/// `name/panda_link3` (the frames of `/tf`; a finger's mimic names its renamed joint), its
/// visuals the collision meshes, every mesh under [`PANDA_URDF_DIR`].
pub fn panda_urdf(name: &str) -> String {
    PANDA_URDF
        .replace(
            &format!("{UPSTREAM}meshes/visual/"),
            &format!("{PANDA_URDF_DIR}meshes/collision/"),
        )
        .replace(".dae\"", ".stl\"")
        .replace(UPSTREAM, PANDA_URDF_DIR)
        .replace("name=\"panda_", &format!("name=\"{name}/panda_"))
        .replace("link=\"panda_", &format!("link=\"{name}/panda_"))
        .replace("joint=\"panda_", &format!("joint=\"{name}/panda_"))
        .replace("<robot name=\"panda\"", &format!("<robot name=\"{name}\""))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assets() -> Assets {
        Assets::of(&tandem_testkit::mission("cooperative"))
    }

    #[test]
    fn every_mesh_the_served_urdf_names_is_served() {
        let a = assets();
        let urdf =
            String::from_utf8(a.fetch("package://tandem/robots/left.urdf").unwrap()).unwrap();
        assert!(urdf.contains("<link name=\"left/panda_link7\""));
        assert!(urdf.contains("<child link=\"left/panda_hand_tcp\""));
        assert!(urdf.contains("<robot name=\"left\""));
        // Every joint a mimic follows is one of the file's (renamed) joints.
        for m in urdf.split("<mimic joint=\"").skip(1) {
            let joint = &m[..m.find('"').unwrap()];
            assert!(
                urdf.contains(&format!("<joint name=\"{joint}\"")),
                "{joint}"
            );
        }
        assert!(urdf.contains("<mimic joint=\"left/panda_finger_joint1\""));
        assert!(!urdf.contains("example-robot-data") && !urdf.contains(".dae"));
        let meshes: Vec<&str> = urdf
            .split("filename=\"")
            .skip(1)
            .map(|s| &s[..s.find('"').unwrap()])
            .collect();
        assert!(
            meshes.len() >= 20,
            "visual and collision meshes: {}",
            meshes.len()
        );
        for m in meshes {
            let bytes = a.fetch(m).unwrap_or_else(|e| panic!("{e}"));
            assert!(bytes.len() > 1000, "{m}");
        }
    }

    #[test]
    fn nothing_outside_the_assets_is_served() {
        let a = assets();
        for uri in [
            "package://tandem/panda_description/meshes/collision/../../../../Cargo.toml",
            "package://tandem/panda_description/urdf/panda.urdf",
            "file:///etc/passwd",
            "package://tandem/robots/../panda_description/meshes/collision/link1.stl",
            "package://other/robots/left.urdf",
        ] {
            assert_eq!(a.fetch(uri), Err(AssetError::Outside(uri.into())), "{uri}");
        }
        assert!(matches!(
            a.fetch("package://tandem/robots/third.urdf"),
            Err(AssetError::NoSuchRobot { .. })
        ));
        assert!(matches!(
            a.fetch("package://tandem/panda_description/meshes/collision/link9.stl"),
            Err(AssetError::Missing(_))
        ));
    }
}
