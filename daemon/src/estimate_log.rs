//! The observer's estimates as rows, one per sensor set taken (or predicted through), handed
//! from the control loop to a writer without blocking or allocating: a bounded channel, and
//! a count of the rows it had no room for (a log that says whether it is whole).

use crossbeam_channel::{Receiver, Sender};

use crate::observer::EstimateStatus;

/// The state's column names, in [`crate::Measurement::state_vector`] order.
pub const STATE_COLUMNS: [&str; 16] = [
    "wheel_fl",
    "wheel_fr",
    "wheel_rl",
    "wheel_rr",
    "seat",
    "heave",
    "pitch",
    "roll",
    "wheel_fl_rate",
    "wheel_fr_rate",
    "wheel_rl_rate",
    "wheel_rr_rate",
    "seat_rate",
    "heave_rate",
    "pitch_rate",
    "roll_rate",
];

/// One estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateRow {
    /// The set's `SENSOR_SET_NUMBER` (one past the last set's when predicted through).
    pub step: u32,
    /// How the estimate was made.
    pub status: EstimateStatus,
    /// The state the laws got, m, rad, m/s and rad/s.
    pub state: [f64; 16],
}

impl EstimateStatus {
    /// As the log writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            EstimateStatus::Updated => "updated",
            EstimateStatus::Predicted => "predicted",
            EstimateStatus::Unobservable => "unobservable",
        }
    }
}

/// The control loop's end of the log.
#[derive(Debug)]
pub struct EstimateSink {
    rows: Sender<EstimateRow>,
    dropped: u64,
}

impl EstimateSink {
    /// A sink holding up to `capacity` rows the writer has not taken yet, allocated now.
    pub fn bounded(capacity: usize) -> (Self, Receiver<EstimateRow>) {
        let (rows, taken) = crossbeam_channel::bounded(capacity);
        (EstimateSink { rows, dropped: 0 }, taken)
    }

    /// Queues a row; one with no room is counted, never waited for.
    pub fn push(&mut self, row: EstimateRow) {
        if self.rows.try_send(row).is_err() {
            self.dropped += 1;
        }
    }

    /// Rows that found the queue full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}
