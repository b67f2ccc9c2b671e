//! Active skyhook: per channel a damper (and optionally a spring) to the sky, F = −c·ẏ − k·y,
//! plus cancelling part of the passive damper so less road motion reaches the body.

use super::allocation::{Allocator, SingularGeometry};
use super::channels::{errors, passive_forces, SEAT};
use super::config::SkyhookConfig;
use super::{ControlLaw, LawName};
use crate::measurement::{Command, CornerMode, Measurement};
use crate::vehicle::Vehicle;

/// Modal active skyhook.
#[derive(Debug, Clone)]
pub struct Skyhook {
    config: SkyhookConfig,
    allocator: Allocator,
    vehicle: Vehicle,
}

impl Skyhook {
    /// For a vehicle.
    pub fn new(config: &SkyhookConfig, vehicle: &Vehicle) -> Result<Self, SingularGeometry> {
        Ok(Skyhook {
            config: config.clone(),
            allocator: Allocator::new(vehicle)?,
            vehicle: vehicle.clone(),
        })
    }
}

impl ControlLaw for Skyhook {
    fn name(&self) -> LawName {
        LawName::Skyhook
    }

    fn step(&mut self, m: &Measurement, _: f64) -> Command {
        let (_, damper) = passive_forces(&self.vehicle, m);
        let e = errors(m);
        let force: [f64; 4] = std::array::from_fn(|ch| {
            -self.config.damping[ch] * e[ch].1
                - self.config.stiffness[ch] * e[ch].0
                - self.config.damper_cancel * damper[ch]
        });
        Command {
            mode: CornerMode::Force,
            corners: self.allocator.corners([force[0], force[1], force[2]]),
            seat: force[SEAT],
        }
    }

    fn reset(&mut self) {}
}
