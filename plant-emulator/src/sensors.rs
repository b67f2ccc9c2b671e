//! What a production car's chassis sensors measure, for the SENSOR frame group: ride-height
//! sensors (suspension deflection), hub accelerometers, a body IMU at the centre of gravity
//! (vertical acceleration, pitch and roll rate), a seat accelerometer and a seat
//! deflection sensor. Ideal sensors: the model's own quantities, exact at the sample.

use crate::model::{DOF, HEAVE, PITCH, ROLL, SEAT};
use crate::sim::Simulation;

/// One sample of every chassis sensor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sensed {
    /// Suspension deflection per corner (body corner minus wheel), m, positive extended.
    pub deflection: [f64; 4],
    /// Vertical acceleration of each wheel hub, m/s².
    pub hub_accel: [f64; 4],
    /// Body vertical acceleration at the centre of gravity, m/s².
    pub body_accel: f64,
    /// Body pitch rate, rad/s.
    pub pitch_rate: f64,
    /// Body roll rate, rad/s.
    pub roll_rate: f64,
    /// Seat vertical acceleration, m/s².
    pub seat_accel: f64,
    /// Seat deflection (seat minus body at the mount), m.
    pub seat_deflection: f64,
}

/// The sensors read on the car as it is now, with the devices' present forces.
pub fn sense(sim: &Simulation) -> Sensed {
    let x = sim.state();
    let (dx, internals) = sim
        .car()
        .derivative(x, &sim.road_now(), &sim.actuators().devices());
    Sensed {
        deflection: internals.deflection,
        hub_accel: [dx[DOF], dx[DOF + 1], dx[DOF + 2], dx[DOF + 3]],
        body_accel: dx[DOF + HEAVE],
        pitch_rate: x[DOF + PITCH],
        roll_rate: x[DOF + ROLL],
        seat_accel: dx[DOF + SEAT],
        seat_deflection: internals.seat_deflection,
    }
}
