//! Loop statistics in HDR histograms, nanoseconds, recorded without allocating.

use hdrhistogram::{Counter, Histogram};
use serde::{Deserialize, Serialize};

/// One latency figure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    pub p999_us: f64,
    /// Largest, µs.
    pub max_us: f64,
}

/// The latency figures of a run.
#[derive(Debug, Clone)]
pub struct LoopStats {
    /// Actual wake-up minus deadline (CLOCK_MONOTONIC).
    pub wake: Histogram<u32>,
    /// Cycle start to command written (CLOCK_MONOTONIC).
    pub compute: Histogram<u32>,
    /// RX timestamp of the last STATE frame used to command written (CLOCK_REALTIME).
    pub sensor_to_actuator: Histogram<u32>,
    /// The compute time by part.
    pub split: ComputeSplit<Histogram<u32>>,
    /// Cycles that missed their deadline.
    pub overruns: u64,
    /// Cycles skipped to catch up after overruns.
    pub skipped: u64,
    /// Overruns in a row so far (a cycle on time ends the streak).
    pub overrun_streak: u64,
    /// The most overruns in a row.
    pub longest_overrun_streak: u64,
    /// Streaks of at least [`LONG_STREAK`] overruns with their times, the first
    /// [`LONG_STREAKS_KEPT`] of a run.
    pub long_streaks: Vec<OverrunStreak>,
    /// Long streaks past the first [`LONG_STREAKS_KEPT`], counted only.
    pub long_streaks_not_kept: u64,
    /// The streak so far began with the cycle that started at this time.
    streak_began_ns: u64,
    /// The streak's last overrun was found at this time.
    streak_last_ns: u64,
}

/// Overruns in a row from which a streak is kept with its times.
pub const LONG_STREAK: u64 = 3;
/// Long streaks kept per run (room reserved up front: recording never allocates).
pub const LONG_STREAKS_KEPT: usize = 256;

/// Overruns in a row, on CLOCK_MONOTONIC, so other processes' records of the same time
/// (a stall of the host, say) can be set beside it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct OverrunStreak {
    /// The first late cycle started, ns.
    pub began_ns: u64,
    /// The last late cycle found itself late, ns.
    pub ended_ns: u64,
    /// Cycles late in a row.
    pub overruns: u64,
}

/// The largest value kept, ns: longer waits are recorded as 1 s.
const HIGHEST_NS: u64 = 1_000_000_000;

/// An empty latency histogram, ns.
pub fn histogram() -> Result<Histogram<u32>, hdrhistogram::CreationError> {
    // 1 ns .. 1 s at 3 significant digits: fixed size (about 80 KiB with 32-bit counts,
    // which hold 99 days of a 500 Hz loop in one bucket), so recording never allocates.
    Histogram::new_with_bounds(1, HIGHEST_NS, 3)
}

impl LoopStats {
    /// Empty histograms.
    pub fn new() -> Result<Self, hdrhistogram::CreationError> {
        Ok(LoopStats {
            wake: histogram()?,
            compute: histogram()?,
            sensor_to_actuator: histogram()?,
            split: ComputeSplit {
                receive: histogram()?,
                law: histogram()?,
                encode: histogram()?,
                send: histogram()?,
            },
            overruns: 0,
            skipped: 0,
            overrun_streak: 0,
            longest_overrun_streak: 0,
            long_streaks: Vec::with_capacity(LONG_STREAKS_KEPT),
            long_streaks_not_kept: 0,
            streak_began_ns: 0,
            streak_last_ns: 0,
        })
    }

    /// A cycle that started at `cycle_start_ns` and found at `now_ns` that it missed its
    /// deadline, `skipped` periods to catch up.
    pub fn overrun(&mut self, skipped: u64, cycle_start_ns: u64, now_ns: u64) {
        self.overruns += 1;
        self.skipped += skipped;
        if self.overrun_streak == 0 {
            self.streak_began_ns = cycle_start_ns;
        }
        self.streak_last_ns = now_ns;
        self.overrun_streak += 1;
        self.longest_overrun_streak = self.longest_overrun_streak.max(self.overrun_streak);
    }

    /// A cycle that kept its deadline: a streak of overruns ends.
    pub fn on_time(&mut self) {
        self.end_streak();
    }

    /// The run is over: a streak still going ends with it.
    pub fn finish(&mut self) {
        self.end_streak();
    }

    fn end_streak(&mut self) {
        if self.overrun_streak >= LONG_STREAK {
            let streak = OverrunStreak {
                began_ns: self.streak_began_ns,
                ended_ns: self.streak_last_ns,
                overruns: self.overrun_streak,
            };
            if self.long_streaks.len() < LONG_STREAKS_KEPT {
                self.long_streaks.push(streak);
            } else {
                self.long_streaks_not_kept += 1;
            }
        }
        self.overrun_streak = 0;
    }
}

/// Counts in bins that double from 1 µs, for log-scale plots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogBins {
    /// Upper edge of each bin, µs (the first bin starts at 0).
    pub upper_us: Vec<f64>,
    /// Samples in each bin.
    pub counts: Vec<u64>,
}

/// The histogram in doubling bins from 1 µs up to its largest value.
pub fn log_bins<T: Counter>(h: &Histogram<T>) -> LogBins {
    let mut bins = LogBins {
        upper_us: Vec::new(),
        counts: Vec::new(),
    };
    if h.is_empty() {
        return bins;
    }
    for step in h.iter_log(1_000, 2.0) {
        bins.upper_us
            .push(h.highest_equivalent(step.value_iterated_to()) as f64 / 1e3);
        bins.counts.push(step.count_since_last_iteration());
    }
    bins
}

/// A cycle's compute time by part, CLOCK_MONOTONIC.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComputeSplit<T> {
    /// Frames taken from the receive thread since the last cycle: decode, E2E and range
    /// checks, assembly into a set.
    pub receive: T,
    /// The state machine and the control law.
    pub law: T,
    /// COMMAND frames (and status frames on status cycles) encoded with E2E.
    pub encode: T,
    /// The COMMAND frames written to the bus (status frames follow, off the clock).
    pub send: T,
}

impl<T> ComputeSplit<T> {
    /// Each part through `f`.
    pub fn map<U>(&self, mut f: impl FnMut(&T) -> U) -> ComputeSplit<U> {
        ComputeSplit {
            receive: f(&self.receive),
            law: f(&self.law),
            encode: f(&self.encode),
            send: f(&self.send),
        }
    }
}

impl ComputeSplit<Histogram<u32>> {
    /// The percentiles of each part.
    pub fn percentiles(&self) -> ComputeSplit<Percentiles> {
        self.map(percentiles)
    }

    /// The buckets of each part.
    pub fn recorded(&self) -> ComputeSplit<Recorded> {
        self.map(recorded)
    }
}

/// Records a value, saturating into the histogram's range.
pub fn record(h: &mut Histogram<u32>, ns: u64) {
    let _ = h.record(ns.clamp(1, HIGHEST_NS));
}

/// The percentiles of a histogram.
pub fn percentiles<T: Counter>(h: &Histogram<T>) -> Percentiles {
    let us = |v: u64| v as f64 / 1000.0;
    Percentiles {
        count: h.len(),
        p50_us: us(h.value_at_quantile(0.5)),
        p99_us: us(h.value_at_quantile(0.99)),
        p999_us: us(h.value_at_quantile(0.999)),
        max_us: us(h.max()),
    }
}

/// A histogram's non-empty buckets as (the bucket's highest value, ns; samples): what
/// separate runs write so their histograms merge into one without loss.
pub type Recorded = Vec<(u64, u64)>;

/// The buckets of a histogram.
pub fn recorded<T: Counter>(h: &Histogram<T>) -> Recorded {
    h.iter_recorded()
        .map(|v| {
            (
                h.highest_equivalent(v.value_iterated_to()),
                v.count_at_value().as_u64(),
            )
        })
        .collect()
}

/// Separate runs' buckets in one histogram, ns, at the precision they were recorded with.
pub fn merged<'a>(
    parts: impl IntoIterator<Item = &'a Recorded>,
) -> Result<Histogram<u64>, hdrhistogram::CreationError> {
    let mut h = Histogram::<u64>::new(3)?;
    for (value, count) in parts.into_iter().flatten() {
        // Auto-resizing: a value too large for the buckets so far widens them.
        let _ = h.record_n((*value).max(1), *count);
    }
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_longest_streak_of_overruns_is_kept_and_a_cycle_on_time_ends_a_streak() {
        let mut stats = LoopStats::new().expect("bounds are valid");
        for (cycle, on_time) in [false, false, true, false, false, false, true, false]
            .into_iter()
            .enumerate()
        {
            let start = cycle as u64 * 10;
            if on_time {
                stats.on_time();
            } else {
                stats.overrun(2, start, start + 7);
            }
        }
        assert_eq!(stats.overruns, 6);
        assert_eq!(stats.skipped, 12);
        assert_eq!(stats.longest_overrun_streak, 3);
        assert_eq!(stats.overrun_streak, 1);
        // Cycles 3-5: the only streak of three; the two at the start are short.
        assert_eq!(
            stats.long_streaks,
            [OverrunStreak {
                began_ns: 30,
                ended_ns: 57,
                overruns: 3
            }]
        );
    }

    #[test]
    fn a_long_streak_open_at_the_end_is_kept_and_past_the_room_kept_streaks_are_counted() {
        let mut stats = LoopStats::new().expect("bounds are valid");
        let room = stats.long_streaks.capacity();
        for n in 0..LONG_STREAKS_KEPT as u64 + 2 {
            for _ in 0..LONG_STREAK {
                stats.overrun(0, n, n);
            }
            stats.on_time();
        }
        assert_eq!(stats.long_streaks.len(), LONG_STREAKS_KEPT);
        assert_eq!(stats.long_streaks_not_kept, 2);
        assert_eq!(stats.long_streaks.capacity(), room, "no allocation");
        let mut open = LoopStats::new().expect("bounds are valid");
        for n in 0..4 {
            open.overrun(1, n * 10, n * 10 + 12);
        }
        open.finish();
        assert_eq!(
            open.long_streaks,
            [OverrunStreak {
                began_ns: 0,
                ended_ns: 42,
                overruns: 4
            }]
        );
    }

    #[test]
    fn runs_merged_from_their_buckets_give_the_percentiles_of_one_run_over_all_samples() {
        let mut whole = histogram().expect("bounds are valid");
        let mut parts = [
            histogram().expect("bounds are valid"),
            histogram().expect("bounds are valid"),
        ];
        for i in 0..20_000u64 {
            // Two runs of different shape: the second has the long tail.
            let ns = if i % 2 == 0 {
                5_000 + i
            } else {
                40_000 + 37 * i
            };
            record(&mut whole, ns);
            record(&mut parts[(i % 2) as usize], ns);
        }
        let merged = merged(parts.iter().map(recorded).collect::<Vec<_>>().iter())
            .expect("3 significant digits are valid");
        assert_eq!(percentiles(&merged), percentiles(&whole));
        assert_eq!(log_bins(&merged), log_bins(&whole));
        assert_ne!(percentiles(&parts[0]).p99_us, percentiles(&whole).p99_us);
    }
}
