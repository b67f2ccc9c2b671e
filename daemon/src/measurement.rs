//! What the control laws read each cycle: the full state, as the STATE frames carry it.

/// Full-state measurement about static equilibrium (x forward, y left, z up; pitch positive
/// nose down, roll positive right side down).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Body heave at the CG, m.
    pub heave: f64,
    /// Body pitch, rad.
    pub pitch: f64,
    /// Body roll, rad.
    pub roll: f64,
    /// Seat heave, m.
    pub seat: f64,
    /// Wheel heaves FL, FR, RL, RR, m.
    pub wheel: [f64; 4],
    /// Body heave rate, m/s.
    pub heave_rate: f64,
    /// Pitch rate, rad/s.
    pub pitch_rate: f64,
    /// Roll rate, rad/s.
    pub roll_rate: f64,
    /// Seat heave rate, m/s.
    pub seat_rate: f64,
    /// Wheel heave rates, m/s.
    pub wheel_rate: [f64; 4],
}

impl Measurement {
    /// As the 16-state vector of the design model: wheels FL..RR, seat, heave, pitch, roll,
    /// then the same rates.
    pub fn state_vector(&self) -> [f64; 16] {
        [
            self.wheel[0],
            self.wheel[1],
            self.wheel[2],
            self.wheel[3],
            self.seat,
            self.heave,
            self.pitch,
            self.roll,
            self.wheel_rate[0],
            self.wheel_rate[1],
            self.wheel_rate[2],
            self.wheel_rate[3],
            self.seat_rate,
            self.heave_rate,
            self.pitch_rate,
            self.roll_rate,
        ]
    }

    /// From the 16-state vector.
    pub fn from_state_vector(x: &[f64; 16]) -> Self {
        Measurement {
            wheel: [x[0], x[1], x[2], x[3]],
            seat: x[4],
            heave: x[5],
            pitch: x[6],
            roll: x[7],
            wheel_rate: [x[8], x[9], x[10], x[11]],
            seat_rate: x[12],
            heave_rate: x[13],
            pitch_rate: x[14],
            roll_rate: x[15],
        }
    }
}

/// What suspd commands: four corner values and the seat force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// How to read `corners`.
    pub mode: CornerMode,
    /// FL, FR, RL, RR: N (force) or N s/m (damping).
    pub corners: [f64; 4],
    /// Seat force, N.
    pub seat: f64,
}

/// Force actuators or variable dampers: the COMMAND frame's `CMD_MODE` table.
pub use suspension_dbc::CmdMode as CornerMode;

impl Command {
    /// No active force: the car rides on its passive suspension.
    pub const ZERO_FORCE: Command = Command {
        mode: CornerMode::Force,
        corners: [0.0; 4],
        seat: 0.0,
    };
}
