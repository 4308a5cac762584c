//! The JSON of a fixed-size array: its entries up to the last one in use. A payload has room
//! for [`crate::MAX_ROBOTS`] robots (and [`crate::MAX_TASKS`] tasks, [`crate::MAX_ACTIONS`]
//! actions) and a mission uses a few; the rest are unused values (zeros), which a recording
//! need not hold. Reading fills them in again, so a value's round trip
//! through JSON is exact, and an older recording's shorter arrays read as well.

use serde::de::{Deserialize, Deserializer, Error};
use serde::ser::{Serialize, Serializer};

/// Serializes `v` without its trailing default entries.
pub fn serialize<S, T, const N: usize>(v: &[T; N], s: S) -> Result<S::Ok, S::Error>
where
    S: Serializer,
    T: Serialize + Default + PartialEq,
{
    without_trailing(v, &T::default(), s)
}

/// Reads at most `N` entries; the rest are defaults.
pub fn deserialize<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Default + Copy,
{
    filled_with(d, T::default())
}

/// The fields written with [`unreached`]: a reader filling in their left-out entries
/// (replay's report of a difference) puts `u64::MAX` there, not zero.
pub const UNREACHED_FIELDS: &[&str] = &["action_start_ticks"];

/// The same for ticks of things not reached yet, whose unused value is `u64::MAX` (a
/// phase's action start ticks).
pub mod unreached {
    use super::*;

    /// Serializes `v` without its trailing `u64::MAX` entries.
    pub fn serialize<S: Serializer, const N: usize>(v: &[u64; N], s: S) -> Result<S::Ok, S::Error> {
        without_trailing(v, &u64::MAX, s)
    }

    /// Reads at most `N` entries; the rest are `u64::MAX`.
    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<[u64; N], D::Error> {
        filled_with(d, u64::MAX)
    }
}

fn without_trailing<S, T>(v: &[T], unused: &T, s: S) -> Result<S::Ok, S::Error>
where
    S: Serializer,
    T: Serialize + PartialEq,
{
    let used = v.iter().rposition(|x| x != unused).map_or(0, |i| i + 1);
    v[..used].serialize(s)
}

fn filled_with<'de, D, T, const N: usize>(d: D, unused: T) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Copy,
{
    let read = Vec::<T>::deserialize(d)?;
    if read.len() > N {
        return Err(D::Error::invalid_length(
            read.len(),
            &format!("at most {N} entries").as_str(),
        ));
    }
    let mut v = [unused; N];
    v[..read.len()].copy_from_slice(&read);
    Ok(v)
}

#[cfg(test)]
mod tests {
    #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq)]
    struct Per {
        #[serde(with = "super")]
        v: [[f64; 2]; 4],
    }

    #[test]
    fn trailing_defaults_are_left_out_and_read_back() {
        let p = Per {
            v: [[1.0, 0.0], [0.0, 0.0], [0.0, -2.5], [0.0, 0.0]],
        };
        let text = serde_json::to_string(&p).unwrap();
        assert_eq!(text, r#"{"v":[[1.0,0.0],[0.0,0.0],[0.0,-2.5]]}"#);
        assert_eq!(serde_json::from_str::<Per>(&text).unwrap(), p);
        let none: Per = serde_json::from_str(r#"{"v":[]}"#).unwrap();
        assert_eq!(none.v, [[0.0; 2]; 4]);
        let e = serde_json::from_str::<Per>(r#"{"v":[[0,0],[0,0],[0,0],[0,0],[0,0]]}"#);
        assert!(e.unwrap_err().to_string().contains("at most 4"), "too many");
    }

    #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq)]
    struct Ticks {
        #[serde(with = "super::unreached")]
        v: [u64; 4],
    }

    #[test]
    fn trailing_unreached_ticks_are_left_out_and_read_back() {
        let t = Ticks {
            v: [0, u64::MAX, 7, u64::MAX],
        };
        let text = serde_json::to_string(&t).unwrap();
        assert_eq!(text, format!(r#"{{"v":[0,{},7]}}"#, u64::MAX));
        assert_eq!(serde_json::from_str::<Ticks>(&text).unwrap(), t);
        let old = format!(r#"{{"v":[0,{m},{m},{m}]}}"#, m = u64::MAX);
        let read = serde_json::from_str::<Ticks>(&old).unwrap();
        assert_eq!(
            read.v,
            [0, u64::MAX, u64::MAX, u64::MAX],
            "a full array reads"
        );
    }
}
