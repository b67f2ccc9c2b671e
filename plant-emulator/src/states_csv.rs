//! `states.csv`: one row per control cycle of a run, the time, the eight positions and the
//! five device forces, written and read through the `csv` crate (its header comes from
//! [`StateRow`]'s fields, so writer and readers cannot disagree on the columns).

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::model::{HEAVE, PITCH, ROLL, SEAT};
use crate::sim::Simulation;

/// One row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateRow {
    /// Simulated time, s.
    pub t: f64,
    /// Wheel heaves, m.
    pub wheel_fl: f64,
    /// Front right.
    pub wheel_fr: f64,
    /// Rear left.
    pub wheel_rl: f64,
    /// Rear right.
    pub wheel_rr: f64,
    /// Seat heave, m.
    pub seat: f64,
    /// Body heave, m.
    pub heave: f64,
    /// Pitch, rad.
    pub pitch: f64,
    /// Roll, rad.
    pub roll: f64,
    /// Device forces, N.
    pub force_fl: f64,
    /// Front right.
    pub force_fr: f64,
    /// Rear left.
    pub force_rl: f64,
    /// Rear right.
    pub force_rr: f64,
    /// Seat actuator.
    pub force_seat: f64,
}

impl StateRow {
    /// The car as it is now.
    pub fn of(sim: &Simulation) -> Self {
        let x = sim.state();
        let f = sim.actuators().forces();
        StateRow {
            t: sim.time(),
            wheel_fl: x[0],
            wheel_fr: x[1],
            wheel_rl: x[2],
            wheel_rr: x[3],
            seat: x[SEAT],
            heave: x[HEAVE],
            pitch: x[PITCH],
            roll: x[ROLL],
            force_fl: f[0],
            force_fr: f[1],
            force_rl: f[2],
            force_rr: f[3],
            force_seat: f[4],
        }
    }
}

/// A writer of rows; the header goes before the first.
pub fn writer<W: Write>(out: W) -> csv::Writer<W> {
    csv::Writer::from_writer(out)
}

/// Every row of a file.
pub fn read(path: &Path) -> Result<Vec<StateRow>, csv::Error> {
    csv::Reader::from_path(path)?.deserialize().collect()
}
