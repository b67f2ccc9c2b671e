//! Recorded road profiles from CSV: `t,fl,fr,rl,rr` per wheel, or `t,left,right` with the
//! rear wheels following after the wheelbase delay. Linear interpolation in time; zero
//! before the first row, the last row held after the end.

use std::path::Path;

use super::{Road, RoadError};

/// A recorded profile.
#[derive(Debug, Clone)]
pub struct CsvRoad {
    times: Vec<f64>,
    /// Per row: FL, FR, RL, RR, or left and right in the first two when `per_track`.
    rows: Vec<[f64; 4]>,
    per_track: bool,
    delay: f64,
}

impl CsvRoad {
    /// Reads and checks a file.
    pub fn load(path: &Path, delay: f64) -> Result<Self, RoadError> {
        let err = |what: String| RoadError::Csv {
            path: path.display().to_string(),
            what,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read: {e}")))?;
        Self::parse(&text, delay).map_err(err)
    }

    /// Parses the text of a file (read with the `csv` crate: fields trimmed, blank lines
    /// skipped; every error names its line).
    pub fn parse(text: &str, delay: f64) -> Result<Self, String> {
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        let names: Vec<String> = reader
            .headers()
            .map_err(|e| format!("line 1: {e}"))?
            .iter()
            .map(str::to_ascii_lowercase)
            .collect();
        let per_track = match names.iter().map(String::as_str).collect::<Vec<_>>()[..] {
            [] | [""] => {
                return Err("empty file; expected a header t,fl,fr,rl,rr or t,left,right".into())
            }
            ["t", "fl", "fr", "rl", "rr"] => false,
            ["t", "left", "right"] => true,
            _ => {
                return Err(format!(
                    "line 1: header {:?}; expected t,fl,fr,rl,rr or t,left,right",
                    names.join(",")
                ))
            }
        };
        let mut times = Vec::new();
        let mut rows = Vec::new();
        for record in reader.records() {
            let record = record.map_err(|e| e.to_string())?;
            let n = record.position().map_or(0, csv::Position::line);
            let fields = record
                .iter()
                .map(|f| {
                    f.parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| format!("line {n}: {f:?} is not a number"))
                })
                .collect::<Result<Vec<f64>, String>>()?;
            if fields.len() != names.len() {
                return Err(format!(
                    "line {n}: {} fields, expected {}",
                    fields.len(),
                    names.len()
                ));
            }
            if times.last().is_some_and(|last| fields[0] <= *last) {
                return Err(format!("line {n}: time {} does not increase", fields[0]));
            }
            times.push(fields[0]);
            let mut row = [0.0; 4];
            row[..fields.len() - 1].copy_from_slice(&fields[1..]);
            rows.push(row);
        }
        if times.is_empty() {
            return Err("no data rows".into());
        }
        Ok(CsvRoad {
            times,
            rows,
            per_track,
            delay,
        })
    }

    /// Time of the last row, s.
    pub fn end_time(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }

    fn row_at(&self, t: f64) -> [f64; 4] {
        let first = self.times[0];
        if t < first {
            return [0.0; 4];
        }
        let i = self.times.partition_point(|&x| x <= t);
        if i >= self.times.len() {
            return self.rows[self.rows.len() - 1];
        }
        let (t0, t1) = (self.times[i - 1], self.times[i]);
        let f = (t - t0) / (t1 - t0);
        let (a, b) = (self.rows[i - 1], self.rows[i]);
        std::array::from_fn(|k| a[k] + f * (b[k] - a[k]))
    }
}

impl Road for CsvRoad {
    fn heights(&self, t: f64) -> [f64; 4] {
        if self.per_track {
            let front = self.row_at(t);
            let rear = self.row_at(t - self.delay);
            [front[0], front[1], rear[0], rear[1]]
        } else {
            self.row_at(t)
        }
    }
}
