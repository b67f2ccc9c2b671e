//! Output files that hold whole lines at every moment, written off the loop's thread: what
//! the loop writes is kept in memory and handed, when the loop says a line is complete and
//! [`FLUSH_EVERY`] has passed, to a writer thread that puts it in the file. A process killed
//! at any instant leaves a file of complete lines, at most that old while the disk keeps up.
//! (A `BufWriter` writes out whenever its buffer fills, often in the middle of a line.) The
//! loop never waits on the disk: a write to a network file system (a VM's shared checkout)
//! was seen to take 24 ms, past the actuators' watchdog. While the writer is still busy with
//! the last chunk, lines wait in memory for the next flush.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How old the file's last line may be while the loop runs.
pub const FLUSH_EVERY: Duration = Duration::from_millis(100);

/// About a second of the CAN log at 500 Hz: no growth in the loop.
const BUFFER_BYTES: usize = 256 * 1024;

/// The writer thread's stack: it only copies bytes to a file.
const WRITER_STACK_BYTES: usize = 64 * 1024;

/// A file written in whole lines; see the module.
#[derive(Debug)]
pub struct WholeLines {
    path: PathBuf,
    pending: Vec<u8>,
    /// An empty buffer kept for the next flush when the writer was behind.
    spare: Option<Vec<u8>>,
    flushed_at: Instant,
    chunks: Option<SyncSender<Vec<u8>>>,
    emptied: Receiver<Vec<u8>>,
    writer: Option<JoinHandle<std::io::Result<()>>>,
}

impl WholeLines {
    /// Creates (truncates) the file and starts its writer thread, which inherits the calling
    /// thread's scheduling: create it before raising the caller's priority.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut file = File::create(path)?;
        // One chunk in flight and one queued; emptied buffers come back for reuse.
        let (chunks, to_write) = sync_channel::<Vec<u8>>(1);
        let (give_back, emptied) = sync_channel::<Vec<u8>>(2);
        let writer = std::thread::Builder::new()
            .name("whole-lines".into())
            .stack_size(WRITER_STACK_BYTES)
            .spawn(move || -> std::io::Result<()> {
                for mut chunk in to_write {
                    file.write_all(&chunk)?;
                    chunk.clear();
                    let _ = give_back.try_send(chunk);
                }
                file.flush()
            })?;
        Ok(WholeLines {
            path: path.to_path_buf(),
            pending: Vec::with_capacity(BUFFER_BYTES),
            // Allocated now, so the first flush allocates nothing (with every page locked,
            // an allocation in the loop is a quarter megabyte paged in then).
            spare: Some(Vec::with_capacity(BUFFER_BYTES)),
            flushed_at: Instant::now(),
            chunks: Some(chunks),
            emptied,
            writer: Some(writer),
        })
    }

    /// Whether [`FLUSH_EVERY`] has passed since the lines were last handed to the writer.
    pub fn due(&self) -> bool {
        self.flushed_at.elapsed() >= FLUSH_EVERY
    }

    /// Hands what is pending to the writer, waits for it to reach the file and ends the
    /// writer: the file is complete, or the error says why not.
    pub fn finish(mut self) -> std::io::Result<()> {
        let pending = std::mem::take(&mut self.pending);
        if let Some(chunks) = self.chunks.take() {
            if !pending.is_empty() && chunks.send(pending).is_err() {
                return self.writer_error();
            }
        }
        self.writer_error()
    }

    /// The writer's end: its error, or `Ok` if it ended cleanly.
    fn writer_error(&mut self) -> std::io::Result<()> {
        self.chunks = None;
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(std::io::Error::other(format!(
                "{}: the writer thread panicked",
                self.path.display()
            ))),
            None => Ok(()),
        }
    }
}

impl Write for WholeLines {
    /// Into memory only.
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.pending.extend_from_slice(bytes);
        Ok(bytes.len())
    }

    /// Everything written so far goes to the writer, without waiting: call it at a line's
    /// end. An error is the writer's, from an earlier chunk.
    fn flush(&mut self) -> std::io::Result<()> {
        let Some(chunks) = self.chunks.as_ref() else {
            return Err(std::io::Error::other(format!(
                "{}: its writer has ended",
                self.path.display()
            )));
        };
        if self.pending.is_empty() {
            self.flushed_at = Instant::now();
            return Ok(());
        }
        let spare = self
            .spare
            .take()
            .or_else(|| self.emptied.try_recv().ok())
            .unwrap_or_else(|| Vec::with_capacity(BUFFER_BYTES));
        let chunk = std::mem::replace(&mut self.pending, spare);
        match chunks.try_send(chunk) {
            Ok(()) => {
                self.flushed_at = Instant::now();
                Ok(())
            }
            // The writer is behind: the lines stay pending, in order, for the next flush,
            // and the empty buffer waits for it too.
            Err(TrySendError::Full(chunk)) => {
                self.spare = Some(std::mem::replace(&mut self.pending, chunk));
                Ok(())
            }
            Err(TrySendError::Disconnected(_)) => self.writer_error(),
        }
    }
}

impl Drop for WholeLines {
    /// What is pending reaches the file before the process goes on (errors are
    /// [`WholeLines::finish`]'s to report).
    fn drop(&mut self) {
        if let Some(chunks) = self.chunks.take() {
            let pending = std::mem::take(&mut self.pending);
            if !pending.is_empty() {
                let _ = chunks.send(pending);
            }
        }
        if let Some(writer) = self.writer.take() {
            let _ = writer.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("whole-lines-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn nothing_reaches_the_file_until_a_flush_and_then_all_of_it() {
        let dir = scratch("flush");
        let path = dir.join("log");
        let mut out = WholeLines::create(&path).unwrap();
        out.write_all(b"first line\nsecond ").unwrap();
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(std::fs::read(&path).unwrap(), b"");
        out.write_all(b"line\n").unwrap();
        out.flush().unwrap();
        assert!(!out.due());
        // The writer thread puts it in the file soon after, without the loop waiting.
        let deadline = Instant::now() + Duration::from_secs(10);
        while std::fs::read(&path).unwrap().is_empty() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "first line\nsecond line\n"
        );
        out.finish().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn lines_flushed_faster_than_the_writer_takes_them_all_reach_the_file_in_order() {
        let dir = scratch("order");
        let path = dir.join("log");
        let mut out = WholeLines::create(&path).unwrap();
        let mut expected = String::new();
        for i in 0..5000 {
            let line = format!("line {i}\n");
            out.write_all(line.as_bytes()).unwrap();
            out.flush().unwrap();
            expected.push_str(&line);
        }
        out.write_all(b"last\n").unwrap();
        expected.push_str("last\n");
        out.finish().unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), expected);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_dropped_file_holds_every_line_written() {
        let dir = scratch("drop");
        let path = dir.join("log");
        let mut out = WholeLines::create(&path).unwrap();
        out.write_all(b"kept\n").unwrap();
        drop(out);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "kept\n");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
