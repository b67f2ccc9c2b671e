//! `states.csv`: one row per control cycle of a run, the time, the eight positions, their
//! rates and the five device forces, written and read through the `csv` crate (its header comes from
//! [`StateRow`]'s fields, so writer and readers cannot disagree on the columns).

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::model::{DOF, HEAVE, PITCH, ROLL, SEAT};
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
    /// Wheel heave rates, m/s.
    pub wheel_fl_rate: f64,
    /// Front right.
    pub wheel_fr_rate: f64,
    /// Rear left.
    pub wheel_rl_rate: f64,
    /// Rear right.
    pub wheel_rr_rate: f64,
    /// Seat heave rate, m/s.
    pub seat_rate: f64,
    /// Body heave rate, m/s.
    pub heave_rate: f64,
    /// Pitch rate, rad/s.
    pub pitch_rate: f64,
    /// Roll rate, rad/s.
    pub roll_rate: f64,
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
            wheel_fl_rate: x[DOF],
            wheel_fr_rate: x[DOF + 1],
            wheel_rl_rate: x[DOF + 2],
            wheel_rr_rate: x[DOF + 3],
            seat_rate: x[DOF + SEAT],
            heave_rate: x[DOF + HEAVE],
            pitch_rate: x[DOF + PITCH],
            roll_rate: x[DOF + ROLL],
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

impl StateRow {
    /// The sixteen states in the model's order: wheels FL..RR, seat, heave, pitch, roll, then
    /// the same rates.
    pub fn state(&self) -> [f64; 16] {
        [
            self.wheel_fl,
            self.wheel_fr,
            self.wheel_rl,
            self.wheel_rr,
            self.seat,
            self.heave,
            self.pitch,
            self.roll,
            self.wheel_fl_rate,
            self.wheel_fr_rate,
            self.wheel_rl_rate,
            self.wheel_rr_rate,
            self.seat_rate,
            self.heave_rate,
            self.pitch_rate,
            self.roll_rate,
        ]
    }
}

/// Every row of a file.
pub fn read(path: &Path) -> Result<Vec<StateRow>, csv::Error> {
    csv::Reader::from_path(path)?.deserialize().collect()
}
