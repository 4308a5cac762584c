//! The file a [`Recorder`](crate::Recorder) writes: a complete MCAP on disk after every
//! flush, so that a killed logger's segment is readable by any standard reader up to its
//! last flush.
//!
//! Why not a `BufWriter<File>`: the mcap writer writes a chunk's header with a placeholder
//! length (2^64-1) and fills it in when the chunk ends, while the chunk's bytes reach the
//! file as the buffer fills. A kill between two flushes left that open chunk at the end of
//! the file, and a finished file's footer was never there: the PyPI `mcap` readers give no
//! message at all from such a file (they stop at the placeholder, or at the missing footer).
//!
//! Here the mcap writer builds each chunk in memory (`disable_seeking`), this sink keeps
//! what was written since the last flush, and a flush writes it together with a provisional
//! end — a DataEnd, a Footer without summary and the magic — in one `pwrite` at the end of
//! the data, on a writer thread. The next flush writes over that end. Between flushes the
//! file is not touched.

use std::fs::File;
use std::io::{Seek, SeekFrom, Write};
use std::os::unix::fs::FileExt;
use std::sync::mpsc::SyncSender;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

use mcap::records::op;

/// Length of [`provisional_end`].
const END_LEN: usize = 50;

/// DataEnd (no CRC), a Footer with no summary section, and the closing magic: what turns
/// the data written so far into a complete MCAP file.
const fn provisional_end() -> [u8; END_LEN] {
    let mut end = [0u8; END_LEN];
    // DataEnd: opcode, length 4, data_section_crc 0 ("not computed").
    end[0] = op::DATA_END;
    end[1] = 4;
    // Footer at 13: opcode, length 20, summary_start 0, summary_offset_start 0, crc 0.
    end[13] = op::FOOTER;
    end[14] = 20;
    // Magic at 42.
    let magic = [0x89, b'M', b'C', b'A', b'P', 0x30, b'\r', b'\n'];
    let mut i = 0;
    while i < magic.len() {
        end[42 + i] = magic[i];
        i += 1;
    }
    end
}

/// What the writer thread reports: whether a write is under way, and its error.
#[derive(Default)]
struct Progress {
    in_flight: bool,
    error: Option<std::io::Error>,
}

/// Shared between the sink and its writer thread.
#[derive(Default)]
pub(crate) struct Written {
    progress: Mutex<Progress>,
    done: Condvar,
}

impl Written {
    /// Blocks until no write is under way: the file then holds every flush so far.
    pub(crate) fn wait(&self) {
        let mut p = self.progress.lock().unwrap_or_else(|e| e.into_inner());
        while p.in_flight {
            p = self.done.wait(p).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Progress> {
        self.progress.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A write for the thread: bytes and the file offset they go to.
type Job = (u64, Vec<u8>);

/// An append-only MCAP destination whose file is a complete MCAP after each `flush`.
///
/// The `pwrite` happens on a writer thread: a disk that stalls (writeback throttling under
/// other I/O can block a write for hundreds of ms) stalls neither the logger's draining nor
/// its heartbeat. A flush while the previous write is still under way leaves its bytes
/// pending for the next one.
pub(crate) struct CompleteAtFlush {
    file: Arc<File>,
    /// Written since the last flush handed to the thread.
    pending: Vec<u8>,
    /// File offset where `pending` goes: the end of the data handed over so far.
    flushed: u64,
    closed: bool,
    jobs: Option<SyncSender<Job>>,
    thread: Option<JoinHandle<()>>,
    written: Arc<Written>,
}

impl CompleteAtFlush {
    pub(crate) fn new(file: File) -> Self {
        let file = Arc::new(file);
        let written = Arc::new(Written::default());
        let (jobs, queue) = std::sync::mpsc::sync_channel::<Job>(1);
        let thread = {
            let (file, written) = (Arc::clone(&file), Arc::clone(&written));
            std::thread::Builder::new()
                .name("mcap-writer".into())
                .spawn(move || {
                    for (offset, bytes) in queue {
                        let result = file.write_all_at(&bytes, offset);
                        let mut p = written.lock();
                        p.in_flight = false;
                        if let Err(e) = result {
                            p.error.get_or_insert(e);
                        }
                        written.done.notify_all();
                    }
                })
                .ok()
        };
        Self {
            file,
            pending: Vec::new(),
            flushed: 0,
            closed: false,
            jobs: thread.is_some().then_some(jobs),
            thread,
            written,
        }
    }

    /// What tells when the file holds every flush.
    pub(crate) fn written(&self) -> Arc<Written> {
        Arc::clone(&self.written)
    }

    fn end(&self) -> u64 {
        self.flushed + self.pending.len() as u64
    }

    /// Waits for the writer, writes what is pending without a provisional end, and cuts
    /// the file there: the finished file (its real summary and footer are the last bytes).
    pub(crate) fn close(&mut self) -> std::io::Result<()> {
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        drop(self.jobs.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if let Some(e) = self.written.lock().error.take() {
            return Err(e);
        }
        self.file.write_all_at(&self.pending, self.flushed)?;
        self.flushed = self.end();
        self.pending.clear();
        self.file.set_len(self.flushed)
    }
}

impl Write for CompleteAtFlush {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.closed {
            return Err(std::io::Error::other("the MCAP file is closed"));
        }
        self.pending.extend_from_slice(buf);
        Ok(buf.len())
    }

    /// Hands the pending bytes and the provisional end to the writer thread, to go at the
    /// end of the data. Nothing pending, or a write still under way: nothing now.
    fn flush(&mut self) -> std::io::Result<()> {
        if self.closed || self.pending.is_empty() {
            return Ok(());
        }
        {
            let mut p = self.written.lock();
            if let Some(e) = p.error.take() {
                return Err(e);
            }
            if p.in_flight {
                return Ok(());
            }
            p.in_flight = true;
        }
        let n = self.pending.len();
        let mut bytes = std::mem::take(&mut self.pending);
        bytes.extend_from_slice(&provisional_end());
        let sent = match &self.jobs {
            Some(jobs) => jobs.send((self.flushed, bytes)).is_ok(),
            None => false,
        };
        if !sent {
            self.written.lock().in_flight = false;
            return Err(std::io::Error::other("the MCAP writer thread is gone"));
        }
        self.flushed += n as u64;
        Ok(())
    }
}

/// Append only: the writer asks for its position, and never seeks elsewhere with
/// `disable_seeking`.
impl Seek for CompleteAtFlush {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        let end = self.end();
        match pos {
            SeekFrom::Start(p) if p == end => Ok(end),
            SeekFrom::Current(0) | SeekFrom::End(0) => Ok(end),
            _ => Err(std::io::Error::new(
                std::io::ErrorKind::Unsupported,
                "the MCAP sink only appends",
            )),
        }
    }
}

/// An unfinished recording (an error on the way) still ends as a readable file: the mcap
/// writer's own drop writes the summary, this writes it out.
impl Drop for CompleteAtFlush {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_records(bytes: &[u8]) -> Vec<u8> {
        mcap::read::LinearReader::new(bytes)
            .unwrap()
            .map(|r| r.unwrap().opcode())
            .collect()
    }

    #[test]
    fn the_file_is_a_complete_mcap_after_every_flush_and_only_then() {
        let dir = std::env::temp_dir().join(format!("tandem-sink-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("flushes.mcap");
        let file = File::create(&path).unwrap();
        let sink = CompleteAtFlush::new(file);
        let written = sink.written();
        let mut w = mcap::WriteOptions::new()
            .disable_seeking(true)
            .create(sink)
            .unwrap();
        let schema = w.add_schema("s", "jsonschema", b"{}").unwrap();
        let channel = w
            .add_channel(schema, "/t", "json", &Default::default())
            .unwrap();
        let message = |w: &mut mcap::Writer<CompleteAtFlush>, seq: u32| {
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: seq,
                log_time: u64::from(seq),
                publish_time: u64::from(seq),
            };
            w.write_to_known_channel(&header, b"{}").unwrap();
        };
        let count = || {
            let bytes = std::fs::read(&path).unwrap();
            let stream = mcap::MessageStream::new(&bytes).unwrap();
            stream.inspect(|m| assert!(m.is_ok(), "{m:?}")).count()
        };
        assert_eq!(
            std::fs::metadata(&path).unwrap().len(),
            0,
            "nothing before a flush"
        );
        message(&mut w, 0);
        w.flush().unwrap();
        written.wait();
        assert_eq!(count(), 1);
        message(&mut w, 1);
        message(&mut w, 2);
        assert_eq!(count(), 1, "the open chunk is in memory only");
        w.flush().unwrap();
        written.wait();
        assert_eq!(count(), 3);
        let bytes = std::fs::read(&path).unwrap();
        let ops = read_records(&bytes);
        assert_eq!(ops[..2], [op::HEADER, op::CHUNK]);
        assert_eq!(ops[ops.len() - 2..], [op::DATA_END, op::FOOTER]);
        assert!(mcap::Summary::read(&bytes).unwrap().is_none());

        w.finish().unwrap();
        w.into_inner().close().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(count(), 3);
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.stats.unwrap().message_count, 3);
        assert_eq!(summary.chunk_indexes.len(), 2);
    }

    #[test]
    fn a_flush_while_a_write_is_under_way_goes_with_the_next() {
        let dir = std::env::temp_dir().join(format!("tandem-sink-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("busy.bin");
        let mut s = CompleteAtFlush::new(File::create(&path).unwrap());
        let written = s.written();
        s.write_all(b"ab").unwrap();
        // A stalled disk: the writer has not finished the last write.
        written.lock().in_flight = true;
        s.flush().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"", "nothing handed over");
        written.lock().in_flight = false;
        s.write_all(b"c").unwrap();
        s.flush().unwrap();
        written.wait();
        let mut want = b"abc".to_vec();
        want.extend_from_slice(&provisional_end());
        assert_eq!(
            std::fs::read(&path).unwrap(),
            want,
            "both flushes' bytes, once"
        );
        s.close().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"abc");
    }

    #[test]
    fn the_provisional_end_is_a_data_end_a_footer_and_the_magic() {
        let mut file = mcap::MAGIC.to_vec();
        file.extend_from_slice(&provisional_end());
        assert_eq!(read_records(&file), [op::DATA_END, op::FOOTER]);
        assert!(provisional_end().ends_with(mcap::MAGIC));
    }

    #[test]
    fn it_only_appends() {
        let dir = std::env::temp_dir().join(format!("tandem-sink-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut s = CompleteAtFlush::new(File::create(dir.join("seek.bin")).unwrap());
        s.write_all(b"abc").unwrap();
        assert_eq!(s.stream_position().unwrap(), 3);
        assert_eq!(s.seek(SeekFrom::Start(3)).unwrap(), 3);
        assert!(s.seek(SeekFrom::Start(0)).is_err());
        s.flush().unwrap();
        s.write_all(b"d").unwrap();
        assert_eq!(s.seek(SeekFrom::End(0)).unwrap(), 4);
    }
}
