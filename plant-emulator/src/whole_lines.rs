//! Output files that hold whole lines at every moment: what the loop writes is kept in
//! memory and reaches the file only when the loop says a line is complete and
//! [`FLUSH_EVERY`] has passed, so a process killed at any instant leaves a file of complete
//! lines at most that old. (A `BufWriter` writes out whenever its buffer fills, often in
//! the middle of a line.)

use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

/// How old the file's last line may be while the loop runs.
pub const FLUSH_EVERY: Duration = Duration::from_millis(100);

/// A file written in whole lines; see the module.
#[derive(Debug)]
pub struct WholeLines {
    file: File,
    pending: Vec<u8>,
    flushed_at: Instant,
}

impl WholeLines {
    /// Creates (truncates) the file.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Ok(WholeLines {
            file: File::create(path)?,
            // About a second of the CAN log at 500 Hz: no growth in the loop.
            pending: Vec::with_capacity(256 * 1024),
            flushed_at: Instant::now(),
        })
    }

    /// Whether [`FLUSH_EVERY`] has passed since the last write to the file.
    pub fn due(&self) -> bool {
        self.flushed_at.elapsed() >= FLUSH_EVERY
    }
}

impl Write for WholeLines {
    /// Into memory only.
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.pending.extend_from_slice(bytes);
        Ok(bytes.len())
    }

    /// Everything written so far goes to the file: call it at a line's end.
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.write_all(&self.pending)?;
        self.pending.clear();
        self.flushed_at = Instant::now();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_reaches_the_file_until_a_flush_and_then_all_of_it() {
        let dir = std::env::temp_dir().join(format!("whole-lines-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("log");
        let mut out = WholeLines::create(&path).unwrap();
        out.write_all(b"first line\nsecond ").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"");
        out.write_all(b"line\n").unwrap();
        out.flush().unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "first line\nsecond line\n"
        );
        assert!(!out.due());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
