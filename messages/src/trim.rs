//! The JSON of a per-robot array: its entries up to the last one in use. A payload has room
//! for [`crate::MAX_ROBOTS`] robots and a mission uses a few; the rest are defaults (zeros),
//! which a recording need not hold. Reading fills them in again, so a value's round trip
//! through JSON is exact, and an older recording's shorter arrays read as well.

use serde::de::{Deserialize, Deserializer, Error};
use serde::ser::{Serialize, Serializer};

/// Serializes `v` without its trailing default entries.
pub fn serialize<S, T, const N: usize>(v: &[T; N], s: S) -> Result<S::Ok, S::Error>
where
    S: Serializer,
    T: Serialize + Default + PartialEq,
{
    let unused = T::default();
    let used = v.iter().rposition(|x| *x != unused).map_or(0, |i| i + 1);
    v[..used].serialize(s)
}

/// Reads at most `N` entries; the rest are defaults.
pub fn deserialize<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Default + Copy,
{
    let read = Vec::<T>::deserialize(d)?;
    if read.len() > N {
        return Err(D::Error::invalid_length(
            read.len(),
            &format!("at most {N} entries").as_str(),
        ));
    }
    let mut v = [T::default(); N];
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
}
