//! Loop statistics in HDR histograms, nanoseconds, recorded without allocating.

use hdrhistogram::Histogram;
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
    pub wake: Histogram<u64>,
    /// Cycle start to command written (CLOCK_MONOTONIC).
    pub compute: Histogram<u64>,
    /// RX timestamp of the last STATE frame used to command written (CLOCK_REALTIME).
    pub sensor_to_actuator: Histogram<u64>,
    /// Cycles that missed their deadline.
    pub overruns: u64,
    /// Cycles skipped to catch up after overruns.
    pub skipped: u64,
}

fn histogram() -> Result<Histogram<u64>, hdrhistogram::CreationError> {
    // 1 ns .. 10 s at 3 significant digits: fixed size, so recording never allocates.
    Histogram::new_with_bounds(1, 10_000_000_000, 3)
}

impl LoopStats {
    /// Empty histograms.
    pub fn new() -> Result<Self, hdrhistogram::CreationError> {
        Ok(LoopStats {
            wake: histogram()?,
            compute: histogram()?,
            sensor_to_actuator: histogram()?,
            overruns: 0,
            skipped: 0,
        })
    }
}

/// Records a value, saturating into the histogram's range.
pub fn record(h: &mut Histogram<u64>, ns: u64) {
    let _ = h.record(ns.clamp(1, 10_000_000_000));
}

/// The percentiles of a histogram.
pub fn percentiles(h: &Histogram<u64>) -> Percentiles {
    let us = |v: u64| v as f64 / 1000.0;
    Percentiles {
        count: h.len(),
        p50_us: us(h.value_at_quantile(0.5)),
        p99_us: us(h.value_at_quantile(0.99)),
        p999_us: us(h.value_at_quantile(0.999)),
        max_us: us(h.max()),
    }
}
