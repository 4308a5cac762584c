//! The part of a URDF the MuJoCo world needs: each link's inertia and collision mesh,
//! each joint's origin, axis and limits. Read with roxmltree; anything else is ignored.

use std::path::{Path, PathBuf};

use nalgebra::{Translation3, UnitQuaternion, Vector3};

use crate::world::WorldError;

/// A pose as URDF writes it: `xyz`, then fixed-axis `rpy`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Origin {
    pub xyz: [f64; 3],
    pub rpy: [f64; 3],
}

impl Origin {
    /// The translation and rotation (`Rz(yaw) Ry(pitch) Rx(roll)`, URDF's convention).
    pub fn parts(&self) -> (Translation3<f64>, UnitQuaternion<f64>) {
        let [r, p, y] = self.rpy;
        (
            Translation3::from(Vector3::from(self.xyz)),
            UnitQuaternion::from_euler_angles(r, p, y),
        )
    }
}

/// A link's inertia.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    pub origin: Origin,
    pub mass: f64,
    /// `ixx iyy izz ixy ixz iyz` (MJCF's `fullinertia` order).
    pub inertia: [f64; 6],
}

/// A link.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    pub name: String,
    pub inertial: Option<Inertial>,
    /// Collision meshes: file and origin.
    pub meshes: Vec<(PathBuf, Origin)>,
}

/// How a joint moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Prismatic,
    Fixed,
}

/// A joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    pub parent: String,
    pub child: String,
    pub origin: Origin,
    pub axis: [f64; 3],
    /// `(lower, upper)` where given.
    pub limit: Option<(f64, f64)>,
}

/// A robot description.
#[derive(Clone, Debug, PartialEq)]
pub struct Urdf {
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
}

impl Urdf {
    /// Reads `path`; `package://PREFIX/` in mesh names resolves to `package_dir`.
    pub fn load(path: &Path, package: &str, package_dir: &Path) -> Result<Self, WorldError> {
        let err = |message: String| WorldError::Robot {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        Self::parse(&text, package, package_dir).map_err(err)
    }

    /// [`Urdf::load`] of a text.
    pub fn parse(text: &str, package: &str, package_dir: &Path) -> Result<Self, String> {
        let doc = roxmltree::Document::parse(text).map_err(|e| e.to_string())?;
        let robot = doc.root_element();
        let mut links = Vec::new();
        let mut joints = Vec::new();
        for n in robot.children().filter(roxmltree::Node::is_element) {
            match n.tag_name().name() {
                "link" => links.push(link(n, package, package_dir)?),
                "joint" => joints.push(joint(n)?),
                _ => {}
            }
        }
        Ok(Self { links, joints })
    }

    /// The link called `name`.
    pub fn link(&self, name: &str) -> Option<&Link> {
        self.links.iter().find(|l| l.name == name)
    }

    /// The joints whose parent is `link`, in file order.
    pub fn children<'a>(&'a self, link: &'a str) -> impl Iterator<Item = &'a Joint> + 'a {
        self.joints.iter().filter(move |j| j.parent == link)
    }
}

fn numbers<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{what} `{s}`: {e}"))?;
    v.try_into()
        .map_err(|_| format!("{what} `{s}`: expected {N} numbers"))
}

fn attr<'a>(n: roxmltree::Node<'a, '_>, name: &str) -> Result<&'a str, String> {
    n.attribute(name)
        .ok_or_else(|| format!("<{}> without `{name}`", n.tag_name().name()))
}

fn child<'a, 'i>(n: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.children().find(|c| c.has_tag_name(tag))
}

fn origin(n: roxmltree::Node) -> Result<Origin, String> {
    let Some(o) = child(n, "origin") else {
        return Ok(Origin::default());
    };
    Ok(Origin {
        xyz: o
            .attribute("xyz")
            .map_or(Ok([0.0; 3]), |s| numbers(s, "xyz"))?,
        rpy: o
            .attribute("rpy")
            .map_or(Ok([0.0; 3]), |s| numbers(s, "rpy"))?,
    })
}

fn link(n: roxmltree::Node, package: &str, package_dir: &Path) -> Result<Link, String> {
    let name = attr(n, "name")?.to_string();
    let inertial = match child(n, "inertial") {
        None => None,
        Some(i) => {
            let mass = child(i, "mass").ok_or("inertial without mass")?;
            let t = child(i, "inertia").ok_or("inertial without inertia")?;
            let mut inertia = [0.0; 6];
            for (k, key) in ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"]
                .iter()
                .enumerate()
            {
                inertia[k] = attr(t, key)?
                    .trim()
                    .parse()
                    .map_err(|e| format!("{name} {key}: {e}"))?;
            }
            Some(Inertial {
                origin: origin(i)?,
                mass: attr(mass, "value")?
                    .trim()
                    .parse()
                    .map_err(|e| format!("{name} mass: {e}"))?,
                inertia,
            })
        }
    };
    let mut meshes = Vec::new();
    for c in n.children().filter(|c| c.has_tag_name("collision")) {
        let Some(m) = child(c, "geometry").and_then(|g| child(g, "mesh")) else {
            continue;
        };
        let file = attr(m, "filename")?;
        let rel = file
            .strip_prefix("package://")
            .and_then(|f| f.strip_prefix(package))
            .map(|f| f.trim_start_matches('/'))
            .ok_or_else(|| format!("{name}: mesh `{file}` is not in package://{package}"))?;
        meshes.push((package_dir.join(rel), origin(c)?));
    }
    Ok(Link {
        name,
        inertial,
        meshes,
    })
}

fn joint(n: roxmltree::Node) -> Result<Joint, String> {
    let name = attr(n, "name")?.to_string();
    let kind = match attr(n, "type")? {
        "revolute" => JointKind::Revolute,
        "prismatic" => JointKind::Prismatic,
        "fixed" => JointKind::Fixed,
        other => return Err(format!("joint {name}: type `{other}` is not modelled")),
    };
    let link_of = |tag: &str| -> Result<String, String> {
        let c = child(n, tag).ok_or_else(|| format!("joint {name} without <{tag}>"))?;
        Ok(attr(c, "link")?.to_string())
    };
    let limit = match child(n, "limit") {
        Some(l) if kind != JointKind::Fixed => Some((
            attr(l, "lower")?
                .trim()
                .parse()
                .map_err(|e| format!("{name} lower: {e}"))?,
            attr(l, "upper")?
                .trim()
                .parse()
                .map_err(|e| format!("{name} upper: {e}"))?,
        )),
        _ => None,
    };
    Ok(Joint {
        kind,
        parent: link_of("parent")?,
        child: link_of("child")?,
        origin: origin(n)?,
        axis: child(n, "axis")
            .and_then(|a| a.attribute("xyz"))
            .map_or(Ok([1.0, 0.0, 0.0]), |s| numbers(s, "axis"))?,
        limit,
        name,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vendored_panda_reads_with_its_chain_and_meshes() {
        let dir = super::super::mjcf::panda_dir();
        let u = Urdf::load(
            &dir.join("urdf/panda.urdf"),
            super::super::mjcf::PACKAGE,
            dir,
        )
        .unwrap();
        let j4 = u.joints.iter().find(|j| j.name == "panda_joint4").unwrap();
        assert_eq!(j4.kind, JointKind::Revolute);
        assert_eq!(j4.limit, Some((-3.0718, -0.0698)));
        assert_eq!(j4.origin.xyz, [0.0825, 0.0, 0.0]);
        let l1 = u.link("panda_link1").unwrap();
        assert_eq!(l1.inertial.unwrap().mass, 4.970684);
        assert!(l1.meshes[0].0.is_file(), "{:?}", l1.meshes);
        assert_eq!(u.children("panda_hand").count(), 3, "tcp and two fingers");
    }

    #[test]
    fn a_broken_urdf_is_an_error_naming_what_is_wrong() {
        let e = Urdf::parse(
            "<robot><joint name=\"j\" type=\"planar\"/></robot>",
            "p",
            Path::new("/"),
        )
        .unwrap_err();
        assert!(e.contains("planar"), "{e}");
        assert!(Urdf::parse("<robot", "p", Path::new("/")).is_err());
    }
}
