//! Checked numbers and poses: every value a config gives is finite and in range, or an
//! error pointing at it.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tandem_robots::frames::rpy_rotation;
use toml::Spanned;

use crate::compile::raw::RawPose;
use crate::error::{ConfigError, Source};
use crate::model::RobotModel;

pub(super) fn finite_positive(
    src: Source,
    v: &Spanned<f64>,
    key: &str,
) -> Result<f64, ConfigError> {
    let x = *v.get_ref();
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(src.error(
            v.span(),
            key,
            format!("expected a finite number > 0, found {x}"),
        ))
    }
}

pub(super) fn finite<const K: usize>(
    src: Source,
    v: &Spanned<[f64; K]>,
    key: &str,
) -> Result<[f64; K], ConfigError> {
    let x = *v.get_ref();
    match x.iter().position(|c| !c.is_finite()) {
        None => Ok(x),
        Some(i) => Err(src.error(
            v.span(),
            key,
            format!("expected finite numbers, element {i} is {}", x[i]),
        )),
    }
}

/// A start pose: every joint finite and inside the model's limits.
pub(super) fn start_pose(
    src: Source,
    q: &Spanned<[Spanned<f64>; 7]>,
    model: &RobotModel,
    key: &str,
) -> Result<[f64; 7], ConfigError> {
    let (lo, hi) = model.joint_limits();
    let mut out = [0.0; 7];
    for (j, v) in q.get_ref().iter().enumerate() {
        let x = *v.get_ref();
        if !(x.is_finite() && lo[j] <= x && x <= hi[j]) {
            return Err(src.error(
                v.span(),
                key,
                format!(
                    "joint {} is {x} rad, outside its limits [{}, {}]",
                    j + 1,
                    lo[j],
                    hi[j]
                ),
            ));
        }
        out[j] = x;
    }
    Ok(out)
}

/// A vehicle start pose: finite, and pitch away from the singularity of the ZYX rate map.
pub(super) fn vehicle_start(
    src: Source,
    v: &Spanned<[f64; 6]>,
    key: &str,
) -> Result<[f64; 6], ConfigError> {
    let eta = finite(src, v, key)?;
    let limit = std::f64::consts::FRAC_PI_2;
    if eta[4].abs() >= limit {
        return Err(src.error(
            v.span(),
            key,
            format!(
                "pitch (element 4) is {} rad: expected |pitch| < pi/2 (the attitude is singular there)",
                eta[4]
            ),
        ));
    }
    Ok(eta)
}

pub(super) fn finite_or(
    src: Source,
    v: &Option<Spanned<f64>>,
    key: &str,
    default: f64,
) -> Result<f64, ConfigError> {
    match v {
        None => Ok(default),
        Some(s) if s.get_ref().is_finite() => Ok(*s.get_ref()),
        Some(s) => Err(src.error(
            s.span(),
            key,
            format!("expected a finite number, found {}", s.get_ref()),
        )),
    }
}

pub(super) fn non_negative_or(
    src: Source,
    v: &Option<Spanned<f64>>,
    key: &str,
    default: f64,
) -> Result<f64, ConfigError> {
    let x = finite_or(src, v, key, default)?;
    if x < 0.0 {
        let span = v.as_ref().map(|s| s.span()).unwrap_or(0..0);
        return Err(src.error(span, key, format!("expected a number >= 0, found {x}")));
    }
    Ok(x)
}

pub(super) fn pose(src: Source, p: &RawPose, key: &str) -> Result<Isometry3<f64>, ConfigError> {
    let xyz = finite(src, &p.xyz, &format!("{key}.xyz"))?;
    let rpy = match &p.rpy {
        Some(r) => finite(src, r, &format!("{key}.rpy"))?,
        None => [0.0; 3],
    };
    let mut rotation = rpy_rotation(&Vector3::from(rpy));
    if let Some(then) = &p.then_rpy {
        let then = finite(src, then, &format!("{key}.then_rpy"))?;
        rotation *= rpy_rotation(&Vector3::from(then));
    }
    Ok(Isometry3::from_parts(
        Translation3::from(Vector3::from(xyz)),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}
