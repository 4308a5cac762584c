//! A payload in CDR, the binary encoding of ROS 2 that Foxglove and the mcap libraries read
//! (MCAP message encoding `cdr`, schema encoding `ros2msg`): what a recording holds.
//!
//! Plain little-endian CDR (encapsulation `00 01 00 00`), each number aligned to its size
//! from the end of the encapsulation. A payload's fields come in the order of its struct,
//! without its padding; a field that its JSON trims to the entries in use ([`crate::trim`])
//! is a sequence of those entries (`float64[]`, `tandem/RobotState[]`); an array of arrays
//! is one flat array (ros2msg has no arrays of arrays; the bytes are the same). The schema
//! text is made from the same field lists as the bytes ([`schema`]), so the two cannot
//! disagree; a unit test checks the field names against the JSON Schema's.

/// Plain CDR, little-endian: the first four bytes of every message.
pub const ENCAPSULATION: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The separator between the definitions of a ros2msg schema.
const SEPARATOR: &str =
    "================================================================================";

/// Why bytes are not a payload's CDR.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// The bytes end before the payload does.
    #[error("the message ends at byte {len}, before its field `{field}`")]
    Short {
        /// Where the bytes end.
        len: usize,
        /// The field being read.
        field: &'static str,
    },
    /// Not plain little-endian CDR.
    #[error("encapsulation {0:02x?}: expected 00 01 (plain little-endian CDR)")]
    Encapsulation([u8; 2]),
    /// A sequence holds more entries than its array has room for.
    #[error("`{field}` has {len} values: at most {max} fit")]
    TooLong {
        /// The field.
        field: &'static str,
        /// Its recorded length.
        len: usize,
        /// Its room.
        max: usize,
    },
    /// A flat sequence's length is not a whole number of its entries.
    #[error("`{field}` has {len} values: not a whole number of entries of {per}")]
    Ragged {
        /// The field.
        field: &'static str,
        /// Its recorded length.
        len: usize,
        /// Values per entry.
        per: usize,
    },
    /// A text field is not a NUL-terminated UTF-8 string that fits.
    #[error("`{0}` is not a NUL-terminated UTF-8 string of at most its room")]
    Text(&'static str),
    /// Bytes are left after the payload.
    #[error("{0} bytes are left after the payload")]
    Trailing(usize),
}

/// Writes one message: the encapsulation, then values, each aligned.
pub struct CdrWriter<'a> {
    buf: &'a mut Vec<u8>,
}

impl<'a> CdrWriter<'a> {
    /// Clears `buf` and starts a message in it (the buffer is reused: no allocation once
    /// it has grown to a payload's size).
    pub fn new(buf: &'a mut Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&ENCAPSULATION);
        Self { buf }
    }

    fn align(&mut self, size: usize) {
        let pad = (size - (self.buf.len() - ENCAPSULATION.len()) % size) % size;
        self.buf.extend(std::iter::repeat_n(0, pad));
    }

    fn bytes<const N: usize>(&mut self, b: [u8; N]) {
        self.align(N);
        self.buf.extend_from_slice(&b);
    }

    /// A string: its length with the NUL, its bytes, the NUL.
    pub fn text(&mut self, s: &str) {
        self.bytes((s.len() as u32 + 1).to_le_bytes());
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
}

/// Reads one message written by [`CdrWriter`].
pub struct CdrReader<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> CdrReader<'a> {
    /// Starts at `data`'s encapsulation, which must be plain little-endian CDR.
    pub fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        match data {
            [0x00, 0x01, _, _, ..] => Ok(Self { data, at: 4 }),
            [a, b, ..] => Err(CdrError::Encapsulation([*a, *b])),
            _ => Err(CdrError::Short {
                len: data.len(),
                field: "encapsulation",
            }),
        }
    }

    fn bytes<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        let start = self.at + (N - (self.at - 4) % N) % N;
        let b = self.data.get(start..start + N).ok_or(CdrError::Short {
            len: self.data.len(),
            field,
        })?;
        self.at = start + N;
        Ok(b.try_into().expect("N bytes"))
    }

    /// A string written by [`CdrWriter::text`].
    pub fn text(&mut self, field: &'static str) -> Result<&'a str, CdrError> {
        let len = u32::from_le_bytes(self.bytes(field)?) as usize;
        let b = self
            .data
            .get(self.at..self.at + len)
            .ok_or(CdrError::Short {
                len: self.data.len(),
                field,
            })?;
        self.at += len;
        match b.split_last() {
            Some((0, s)) => std::str::from_utf8(s).map_err(|_| CdrError::Text(field)),
            _ => Err(CdrError::Text(field)),
        }
    }

    /// Ok when every byte was read.
    pub fn end(&self) -> Result<(), CdrError> {
        match self.data.len() - self.at {
            0 => Ok(()),
            n => Err(CdrError::Trailing(n)),
        }
    }
}

/// The struct definitions a schema needs, in the order they were met (each once).
#[derive(Default)]
pub struct Defs {
    defs: Vec<(&'static str, String)>,
}

impl Defs {
    /// Defines `name` with its field lines (once) and gives the name a field uses.
    pub fn define(&mut self, name: &'static str, fields: String) -> String {
        if !self.defs.iter().any(|(n, _)| *n == name) {
            self.defs.push((name, fields));
        }
        name.to_string()
    }
}

/// A value in CDR: its type as ros2msg names it, and its bytes.
pub trait Cdr: Sized {
    /// How many values of the base type this is (an array's entries, flattened; 1 for a
    /// number or a struct).
    const FLAT: usize = 1;
    /// The base type (`float64`, `tandem/RobotState`), defining the structs it needs.
    fn base(defs: &mut Defs) -> String;
    /// Writes the value.
    fn put(&self, w: &mut CdrWriter<'_>);
    /// Reads a value; `field` names it in an error.
    fn take(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, CdrError>;
}

macro_rules! numbers {
    ($($t:ty = $ros:literal),*) => {$(
        impl Cdr for $t {
            fn base(_: &mut Defs) -> String {
                $ros.to_string()
            }
            fn put(&self, w: &mut CdrWriter<'_>) {
                w.bytes(self.to_le_bytes());
            }
            fn take(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, CdrError> {
                r.bytes(field).map(<$t>::from_le_bytes)
            }
        }
    )*};
}

numbers!(
    f64 = "float64",
    u64 = "uint64",
    u32 = "uint32",
    i32 = "int32",
    u8 = "uint8"
);

impl<T: Cdr + Copy + Default, const N: usize> Cdr for [T; N] {
    const FLAT: usize = N * T::FLAT;
    fn base(defs: &mut Defs) -> String {
        T::base(defs)
    }
    fn put(&self, w: &mut CdrWriter<'_>) {
        self.iter().for_each(|x| x.put(w));
    }
    fn take(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, CdrError> {
        let mut a = [T::default(); N];
        for x in &mut a {
            *x = T::take(r, field)?;
        }
        Ok(a)
    }
}

/// A field written whole: a number, a struct, a fixed array (`float64[7]`).
pub mod whole {
    use super::*;

    /// The field's line of its struct's definition.
    pub fn line<S, F: Cdr>(out: &mut String, defs: &mut Defs, name: &str, _: fn(&S) -> &F) {
        let base = F::base(defs);
        match F::FLAT {
            1 => out.push_str(&format!("{base} {name}\n")),
            n => out.push_str(&format!("{base}[{n}] {name}\n")),
        }
    }

    /// Writes it.
    pub fn put<F: Cdr>(v: &F, w: &mut CdrWriter<'_>) {
        v.put(w);
    }

    /// Reads it.
    pub fn take<F: Cdr>(r: &mut CdrReader<'_>, field: &'static str) -> Result<F, CdrError> {
        F::take(r, field)
    }
}

/// A fixed array written as the sequence of its entries up to the last one in use (as
/// its JSON, [`crate::trim`]); reading fills in the rest.
pub mod trim {
    use super::*;

    /// The field's line: a sequence of the base type.
    pub fn line<S, T: Cdr, const N: usize>(
        out: &mut String,
        defs: &mut Defs,
        name: &str,
        _: fn(&S) -> &[T; N],
    ) {
        out.push_str(&format!("{}[] {name}\n", T::base(defs)));
    }

    /// Writes the entries up to the last that is not the default.
    pub fn put<T: Cdr + Default + PartialEq, const N: usize>(v: &[T; N], w: &mut CdrWriter<'_>) {
        put_used(v, &T::default(), w);
    }

    /// Reads at most `N` entries; the rest are defaults.
    pub fn take<T: Cdr + Copy + Default, const N: usize>(
        r: &mut CdrReader<'_>,
        field: &'static str,
    ) -> Result<[T; N], CdrError> {
        take_used(r, field, T::default())
    }

    pub(super) fn put_used<T: Cdr + PartialEq>(v: &[T], unused: &T, w: &mut CdrWriter<'_>) {
        let used = v.iter().rposition(|x| x != unused).map_or(0, |i| i + 1);
        ((used * T::FLAT) as u32).put(w);
        v[..used].iter().for_each(|x| x.put(w));
    }

    pub(super) fn take_used<T: Cdr + Copy, const N: usize>(
        r: &mut CdrReader<'_>,
        field: &'static str,
        unused: T,
    ) -> Result<[T; N], CdrError> {
        let len = u32::take(r, field)? as usize;
        let per = T::FLAT;
        if !len.is_multiple_of(per) {
            return Err(CdrError::Ragged { field, len, per });
        }
        if len / per > N {
            return Err(CdrError::TooLong {
                field,
                len,
                max: N * per,
            });
        }
        let mut a = [unused; N];
        for x in &mut a[..len / per] {
            *x = T::take(r, field)?;
        }
        Ok(a)
    }
}

/// Ticks of things not reached yet, trimmed as [`trim`] but with `u64::MAX` unused (as
/// [`crate::trim::unreached`]).
pub mod unreached {
    use super::*;

    pub use super::trim::line;

    /// Writes the ticks up to the last reached one.
    pub fn put<const N: usize>(v: &[u64; N], w: &mut CdrWriter<'_>) {
        trim::put_used(v, &u64::MAX, w);
    }

    /// Reads at most `N` ticks; the rest are `u64::MAX`.
    pub fn take<const N: usize>(
        r: &mut CdrReader<'_>,
        field: &'static str,
    ) -> Result<[u64; N], CdrError> {
        trim::take_used(r, field, u64::MAX)
    }
}

/// Implements [`Cdr`] for a struct from its fields, each written [`whole`], [`trim`] or
/// [`unreached`]; fields not listed (the padding) read as the default's.
#[macro_export]
macro_rules! cdr_struct {
    ($t:ty = $name:literal { $($f:ident: $how:ident),* $(,)? }) => {
        impl $crate::cdr::Cdr for $t {
            fn base(defs: &mut $crate::cdr::Defs) -> String {
                let mut text = String::new();
                $($crate::cdr::$how::line(&mut text, defs, stringify!($f), |s: &$t| &s.$f);)*
                defs.define($name, text)
            }
            fn put(&self, w: &mut $crate::cdr::CdrWriter<'_>) {
                $($crate::cdr::$how::put(&self.$f, w);)*
            }
            fn take(
                r: &mut $crate::cdr::CdrReader<'_>,
                _: &'static str,
            ) -> Result<Self, $crate::cdr::CdrError> {
                let mut v = <$t>::default();
                $(v.$f = $crate::cdr::$how::take(r, stringify!($f))?;)*
                Ok(v)
            }
        }
    };
}

/// The ros2msg schema of `T`: its own fields, then each struct it uses after a separator,
/// as `MSG: tandem/Name` and its fields.
pub fn schema<T: Cdr>() -> String {
    let mut defs = Defs::default();
    T::base(&mut defs);
    let Some((_, root)) = defs.defs.pop() else {
        return String::new();
    };
    let mut out = root;
    for (name, text) in defs.defs {
        out.push_str(&format!("{SEPARATOR}\nMSG: {name}\n{text}"));
    }
    out
}

/// `v` as one CDR message in `buf` (cleared first).
pub fn encode<T: Cdr>(v: &T, buf: &mut Vec<u8>) {
    v.put(&mut CdrWriter::new(buf));
}

/// The `T` of one CDR message, every byte of it.
pub fn decode<T: Cdr>(data: &[u8]) -> Result<T, CdrError> {
    let mut r = CdrReader::new(data)?;
    let v = T::take(&mut r, "payload")?;
    r.end()?;
    Ok(v)
}
