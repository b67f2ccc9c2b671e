//! Every active force within the actuator's limits: saturation and a slew-rate limit on the
//! command, per channel.

use super::{ControlLaw, LawName};
use crate::measurement::{Command, CornerMode, Measurement};
use crate::vehicle::Vehicle;

/// Saturates and rate-limits the forces of a law.
#[derive(Debug)]
pub struct Limited<L> {
    law: L,
    limit: [f64; 5],
    max_step: f64,
    last: [f64; 5],
}

impl<L: ControlLaw> Limited<L> {
    /// Wraps a law for a vehicle's actuators at control period `dt`.
    pub fn new(law: L, vehicle: &Vehicle, dt: f64) -> Self {
        let c = vehicle.corner_force_limit;
        Limited {
            law,
            limit: [c, c, c, c, vehicle.seat_force_limit],
            max_step: vehicle.force_rate_limit * dt,
            last: [0.0; 5],
        }
    }

    /// The wrapped law.
    pub fn inner(&self) -> &L {
        &self.law
    }
}

impl<L: ControlLaw> ControlLaw for Limited<L> {
    fn name(&self) -> LawName {
        self.law.name()
    }

    fn step(&mut self, measurement: &Measurement, dt: f64) -> Command {
        let raw = self.law.step(measurement, dt);
        if raw.mode != CornerMode::Force {
            return raw;
        }
        let wanted = [
            raw.corners[0],
            raw.corners[1],
            raw.corners[2],
            raw.corners[3],
            raw.seat,
        ];
        let mut out = [0.0; 5];
        for i in 0..5 {
            let target = if wanted[i].is_finite() {
                wanted[i].clamp(-self.limit[i], self.limit[i])
            } else {
                0.0
            };
            out[i] = self.last[i] + (target - self.last[i]).clamp(-self.max_step, self.max_step);
        }
        self.last = out;
        Command {
            mode: CornerMode::Force,
            corners: [out[0], out[1], out[2], out[3]],
            seat: out[4],
        }
    }

    fn reset(&mut self) {
        self.law.reset();
        self.last = [0.0; 5];
    }

    fn adaptation_within_bounds(&self) -> Option<bool> {
        self.law.adaptation_within_bounds()
    }
}
