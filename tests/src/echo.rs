//! What `echo-peer` (the latency anchor in suspd's place) reports.

use serde::{Deserialize, Serialize};
use suspd::runtime::stats::{LogBins, Percentiles, Recorded};

/// The echo peer's summary, printed and written with `--stats`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EchoSummary {
    /// The bus.
    pub bus: String,
    /// The SCHED_FIFO priority it ran at, when asked for and granted.
    pub fifo_priority: Option<u8>,
    /// Sets answered with a command.
    pub sets_answered: u64,
    /// RX timestamp of a set's last frame to the command written, CLOCK_REALTIME.
    pub sensor_to_actuator: Percentiles,
    /// The same in doubling bins.
    pub sensor_to_actuator_bins: LogBins,
    /// The same bucket by bucket, so separate runs merge.
    pub sensor_to_actuator_recorded: Recorded,
}
