//! `--estimate-log`: the writer thread that turns the control loop's estimate rows into CSV
//! (`step,status,` then the sixteen states), at the default scheduler, off the hot path.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, RecvTimeoutError};
use serde::{Deserialize, Serialize};

use crate::estimate_log::{EstimateRow, EstimateSink, STATE_COLUMNS};

/// Rows the loop may be ahead of the writer: 16 s at 500 Hz (1.1 MB), allocated at start.
pub const QUEUE_ROWS: usize = 1 << 13;

/// What the log holds, for `--stats`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EstimateLogSummary {
    /// The file.
    pub path: PathBuf,
    /// Rows written.
    pub rows: u64,
    /// Rows the loop made that found the writer's queue full (not in the file).
    pub dropped: u64,
    /// Why writing stopped early, if it did.
    pub error: Option<String>,
}

/// The running writer.
#[derive(Debug)]
pub struct EstimateWriter {
    path: PathBuf,
    thread: JoinHandle<std::io::Result<u64>>,
}

impl EstimateWriter {
    /// Creates `path`, writes the header and starts the thread; the sink goes to the core.
    pub fn start(path: &Path) -> std::io::Result<(Self, EstimateSink)> {
        let mut out = BufWriter::new(File::create(path)?);
        write!(out, "step,status")?;
        for name in STATE_COLUMNS {
            write!(out, ",{name}")?;
        }
        writeln!(out)?;
        let (sink, rows) = EstimateSink::bounded(QUEUE_ROWS);
        let thread = std::thread::Builder::new()
            .name("suspd-estimates".into())
            .spawn(move || write_rows(out, rows))?;
        Ok((
            EstimateWriter {
                path: path.to_path_buf(),
                thread,
            },
            sink,
        ))
    }

    /// Closes the log once the sink is back from the core: every queued row is written.
    pub fn finish(self, sink: EstimateSink) -> EstimateLogSummary {
        let dropped = sink.dropped();
        drop(sink);
        let (rows, error) = match self.thread.join() {
            Ok(Ok(rows)) => (rows, None),
            Ok(Err(e)) => (0, Some(e.to_string())),
            Err(_) => (0, Some("the writer thread panicked".to_string())),
        };
        EstimateLogSummary {
            path: self.path,
            rows,
            dropped,
            error,
        }
    }
}

/// How old the file's last row may be while suspd runs: rows go out whole (one write each,
/// which a `BufWriter` never splits) and at least this often, so a killed suspd leaves a
/// log of complete rows.
pub const FLUSH_EVERY: Duration = Duration::from_millis(100);

fn write_rows(mut out: BufWriter<File>, rows: Receiver<EstimateRow>) -> std::io::Result<u64> {
    use std::fmt::Write as _;
    let mut written = 0;
    let mut line = String::with_capacity(512);
    let mut flushed_at = Instant::now();
    loop {
        match rows.recv_timeout(FLUSH_EVERY.saturating_sub(flushed_at.elapsed())) {
            Ok(row) => {
                line.clear();
                let _ = write!(line, "{},{}", row.step, row.status.as_str());
                for x in row.state {
                    let _ = write!(line, ",{x}");
                }
                line.push('\n');
                out.write_all(line.as_bytes())?;
                written += 1;
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        if flushed_at.elapsed() >= FLUSH_EVERY {
            out.flush()?;
            flushed_at = Instant::now();
        }
    }
    out.flush()?;
    Ok(written)
}
