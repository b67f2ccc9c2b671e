//! PID per channel on heave, pitch, roll and seat (reference zero), with a bounded integrator.

use super::allocation::{Allocator, SingularGeometry};
use super::channels::{errors, SEAT};
use super::config::PidConfig;
use super::{ControlLaw, LawName};
use crate::measurement::{Command, CornerMode, Measurement};
use crate::vehicle::Vehicle;

/// PID.
#[derive(Debug, Clone)]
pub struct Pid {
    config: PidConfig,
    allocator: Allocator,
    integral: [f64; 4],
    integral_limit: [f64; 4],
}

impl Pid {
    /// For a vehicle.
    pub fn new(config: &PidConfig, vehicle: &Vehicle) -> Result<Self, SingularGeometry> {
        let reach = vehicle.channel_reach();
        let integral_limit = std::array::from_fn(|ch| config.integral_limit * reach[ch]);
        Ok(Pid {
            config: config.clone(),
            allocator: Allocator::new(vehicle)?,
            integral: [0.0; 4],
            integral_limit,
        })
    }
}

impl ControlLaw for Pid {
    fn name(&self) -> LawName {
        LawName::Pid
    }

    fn step(&mut self, m: &Measurement, dt: f64) -> Command {
        let e = errors(m);
        let mut force = [0.0; 4];
        for ch in 0..4 {
            let limit = self.integral_limit[ch];
            self.integral[ch] =
                (self.integral[ch] + self.config.ki[ch] * e[ch].0 * dt).clamp(-limit, limit);
            force[ch] =
                -(self.config.kp[ch] * e[ch].0 + self.integral[ch] + self.config.kd[ch] * e[ch].1);
        }
        Command {
            mode: CornerMode::Force,
            corners: self.allocator.corners([force[0], force[1], force[2]]),
            seat: force[SEAT],
        }
    }

    fn reset(&mut self) {
        self.integral = [0.0; 4];
    }
}
