//! The four controlled outputs (heave, pitch, roll, seat) and the passive forces acting on
//! them, from the full-state measurement and the nominal vehicle.

use crate::design_model::{corner_gradient, seat_gradient};
use crate::measurement::Measurement;
use crate::vehicle::Vehicle;

/// Channel order.
pub const HEAVE: usize = 0;
/// Channel order.
pub const PITCH: usize = 1;
/// Channel order.
pub const ROLL: usize = 2;
/// Channel order.
pub const SEAT: usize = 3;
/// Names, in channel order.
pub const NAMES: [&str; 4] = ["heave", "pitch", "roll", "seat"];

/// Output and its rate per channel: (e, ė) with the reference at zero.
pub fn errors(m: &Measurement) -> [(f64, f64); 4] {
    [
        (m.heave, m.heave_rate),
        (m.pitch, m.pitch_rate),
        (m.roll, m.roll_rate),
        (m.seat, m.seat_rate),
    ]
}

/// Deflections and their rates of the four struts and the seat, from the measured state.
pub fn deflections(vehicle: &Vehicle, m: &Measurement) -> ([f64; 5], [f64; 5]) {
    let x = m.state_vector();
    let dot = |g: &[f64; 8], offset: usize| {
        g.iter()
            .enumerate()
            .map(|(i, gi)| gi * x[offset + i])
            .sum::<f64>()
    };
    let mut d = [0.0; 5];
    let mut v = [0.0; 5];
    for corner in 0..4 {
        let g = corner_gradient(vehicle, corner);
        d[corner] = dot(&g, 0);
        v[corner] = dot(&g, 8);
    }
    if vehicle.has_seat() {
        let g = seat_gradient(vehicle);
        d[4] = dot(&g, 0);
        v[4] = dot(&g, 8);
    }
    (d, v)
}

/// Generalised passive spring and damper forces on heave, pitch, roll and seat, split as
/// (spring part, damper part), from the nominal model.
pub fn passive_forces(vehicle: &Vehicle, m: &Measurement) -> ([f64; 4], [f64; 4]) {
    let (d, v) = deflections(vehicle, m);
    let springs = vehicle.springs();
    let xy = vehicle.corner_xy();
    let mut spring = [0.0; 4];
    let mut damper = [0.0; 4];
    for corner in 0..4 {
        let (x, y) = xy[corner];
        let fs = -springs[corner] * d[corner];
        let fd = -vehicle.damping * v[corner];
        for (out, f) in [(&mut spring, fs), (&mut damper, fd)] {
            out[HEAVE] += f;
            out[PITCH] -= x * f;
            out[ROLL] += y * f;
        }
    }
    if vehicle.has_seat() {
        let fs = -vehicle.seat_spring * d[4];
        let fd = -vehicle.seat_damping * v[4];
        spring[SEAT] = fs;
        damper[SEAT] = fd;
    }
    (spring, damper)
}
