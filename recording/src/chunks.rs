//! The records of an MCAP file with its chunks opened, every size checked before anything
//! is allocated for it. The mcap crate's chunk readers size their buffer from the chunk's
//! header as written, so one flipped bit in a damaged file asked for exabytes and aborted
//! the reader (found by tests/integration/fuzz.rs). Here a chunk that claims more than
//! [`MAX_CHUNK_BYTES`], or whose bytes do not match its header, ends the reading there,
//! as any other damaged record does.

use mcap::read::{LinearReader, Options};
use mcap::records::{ChunkHeader, Record};

/// The most bytes a chunk may hold uncompressed. The recorder closes a chunk every 100 ms
/// or 128 plant states, a few hundred kilobytes; a header claiming more is damage.
pub const MAX_CHUNK_BYTES: u64 = 64 << 20;

/// A chunk that cannot be opened.
#[derive(Debug, thiserror::Error)]
pub enum ChunkError {
    /// Its header claims more than [`MAX_CHUNK_BYTES`].
    #[error("a chunk of {0} bytes (at most {MAX_CHUNK_BYTES})")]
    TooLarge(u64),
    /// A compression the recorder does not write.
    #[error("a chunk compressed with `{0}` (expected zstd or none)")]
    Compression(String),
    /// Its bytes do not decompress to what its header says.
    #[error("a damaged chunk: {0}")]
    Damaged(String),
}

/// The top-level records of `bytes` (chunks whole), each read or the error that ends the
/// reading: a file without its end (a writer killed) reads up to there.
pub fn top_level(bytes: &[u8]) -> impl Iterator<Item = mcap::McapResult<Record<'_>>> {
    let reader = LinearReader::new_with_options(bytes, Options::IgnoreEndMagic.into());
    let (reader, failed) = match reader {
        Ok(r) => (Some(r), None),
        Err(e) => (None, Some(Err(e))),
    };
    failed.into_iter().chain(reader.into_iter().flatten())
}

/// The uncompressed bytes of a chunk, checked against its header's length and CRC.
pub fn open(header: &ChunkHeader, data: &[u8]) -> Result<Vec<u8>, ChunkError> {
    let size = header.uncompressed_size;
    if size > MAX_CHUNK_BYTES {
        return Err(ChunkError::TooLarge(size));
    }
    let bytes = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size as usize)
            .map_err(|e| ChunkError::Damaged(e.to_string()))?,
        other => return Err(ChunkError::Compression(other.to_string())),
    };
    if bytes.len() as u64 != size {
        return Err(ChunkError::Damaged(format!(
            "{} bytes, its header says {size}",
            bytes.len()
        )));
    }
    let crc = header.uncompressed_crc;
    if crc != 0 && crc32fast::hash(&bytes) != crc {
        return Err(ChunkError::Damaged("its CRC does not match".into()));
    }
    Ok(bytes)
}

/// The records of an opened chunk, up to a damaged one (no record longer than the chunk).
pub fn records(opened: &[u8]) -> impl Iterator<Item = Record<'_>> {
    LinearReader::sans_magic(opened).map_while(Result::ok)
}

/// The longest top-level record read: a chunk of [`MAX_CHUNK_BYTES`] stored uncompressed,
/// with room for its header and indexes. A length beyond it is damage.
const MAX_RECORD_BYTES: usize = (MAX_CHUNK_BYTES as usize) + (1 << 20);

/// Calls `f` on every record of the MCAP file read from `file` (after its magic) in file
/// order, the records of each chunk in its place, until `f` fails or a record is damaged.
/// True when it read to the end. One record is held at a time, so memory does not grow
/// with the file.
pub fn for_each_record<E>(
    file: impl std::io::Read,
    mut f: impl FnMut(Record<'_>) -> Result<(), E>,
) -> Result<bool, E> {
    let mut file = file;
    let options = mcap::sans_io::LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_emit_chunks(true)
        .with_record_length_limit(MAX_RECORD_BYTES);
    let mut reader = mcap::sans_io::LinearReader::new_with_options(options);
    while let Some(event) = reader.next_event() {
        let record = match event {
            Ok(mcap::sans_io::LinearReadEvent::ReadRequest(n)) => {
                let Ok(read) = file.read(reader.insert(n)) else {
                    return Ok(false);
                };
                reader.notify_read(read);
                continue;
            }
            Ok(mcap::sans_io::LinearReadEvent::Record { opcode, data }) => {
                match mcap::parse_record(opcode, data) {
                    Ok(r) => r,
                    Err(_) => return Ok(false),
                }
            }
            Err(_) => return Ok(false),
        };
        match record {
            Record::Chunk { header, data } => {
                let Ok(opened) = open(&header, &data) else {
                    return Ok(false);
                };
                for r in LinearReader::sans_magic(&opened) {
                    let Ok(r) = r else {
                        return Ok(false);
                    };
                    f(r)?;
                }
            }
            other => f(other)?,
        }
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(size: u64, compression: &str, crc: u32) -> ChunkHeader {
        ChunkHeader {
            message_start_time: 0,
            message_end_time: 0,
            uncompressed_size: size,
            uncompressed_crc: crc,
            compression: compression.into(),
            compressed_size: 0,
        }
    }

    #[test]
    fn a_chunk_claiming_more_than_the_bound_is_refused_before_any_allocation() {
        let e = open(&header(u64::MAX / 3, "zstd", 0), &[1, 2, 3]).unwrap_err();
        assert!(matches!(e, ChunkError::TooLarge(_)), "{e}");
    }

    #[test]
    fn a_chunk_is_checked_against_its_length_and_crc() {
        let data = b"twelve bytes";
        let crc = crc32fast::hash(data);
        assert_eq!(open(&header(12, "", crc), data).unwrap(), data);
        let e = open(&header(13, "", crc), data).unwrap_err();
        assert!(
            e.to_string().contains("12 bytes, its header says 13"),
            "{e}"
        );
        let e = open(&header(12, "", crc ^ 1), data).unwrap_err();
        assert!(e.to_string().contains("CRC"), "{e}");
        let packed = zstd::bulk::compress(data, 3).unwrap();
        assert_eq!(open(&header(12, "zstd", crc), &packed).unwrap(), data);
        let e = open(&header(12, "lz4", crc), &packed).unwrap_err();
        assert!(matches!(e, ChunkError::Compression(_)), "{e}");
    }
}
