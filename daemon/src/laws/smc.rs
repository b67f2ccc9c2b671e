//! Sliding mode control (paper eqs. 9-14) per channel: surface s = ė + λe; equivalent
//! control u_eq cancels the chosen fractions of the nominal passive spring and damper forces
//! and −Mλė holds ṡ = 0; the switching term −M k sat(s/φ) (or tanh) drives s to zero.

use super::allocation::{Allocator, SingularGeometry};
use super::channels::{errors, passive_forces, SEAT};
use super::config::{EquivalentControl, SmcConfig};
use super::{ControlLaw, LawName};
use crate::measurement::{Command, CornerMode, Measurement};
use crate::vehicle::Vehicle;

/// Boundary layer shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Boundary {
    /// sat(s/φ).
    Saturation,
    /// tanh(s/φ).
    Tanh,
}

/// The equivalent control of one cycle: −(β_k spring + β_c damper) − M λ ė per channel.
pub fn equivalent_control(
    equivalent: &EquivalentControl,
    vehicle: &Vehicle,
    m: &Measurement,
    lambda: &[f64; 4],
) -> [f64; 4] {
    let (spring, damper) = passive_forces(vehicle, m);
    let inertia = vehicle.channel_inertia();
    let e = errors(m);
    std::array::from_fn(|ch| {
        -(equivalent.spring_cancel[ch] * spring[ch] + equivalent.damper_cancel[ch] * damper[ch])
            - inertia[ch] * lambda[ch] * e[ch].1
    })
}

/// Sliding mode controller.
#[derive(Debug, Clone)]
pub struct Smc {
    config: SmcConfig,
    boundary: Boundary,
    allocator: Allocator,
    vehicle: Vehicle,
}

impl Smc {
    /// For a vehicle.
    pub fn new(
        config: &SmcConfig,
        vehicle: &Vehicle,
        boundary: Boundary,
    ) -> Result<Self, SingularGeometry> {
        Ok(Smc {
            config: config.clone(),
            boundary,
            allocator: Allocator::new(vehicle)?,
            vehicle: vehicle.clone(),
        })
    }
}

impl ControlLaw for Smc {
    fn name(&self) -> LawName {
        match self.boundary {
            Boundary::Saturation => LawName::SmcSat,
            Boundary::Tanh => LawName::SmcTanh,
        }
    }

    fn step(&mut self, m: &Measurement, _: f64) -> Command {
        let c = &self.config;
        let u_eq = equivalent_control(&c.equivalent, &self.vehicle, m, &c.lambda);
        let inertia = self.vehicle.channel_inertia();
        let e = errors(m);
        let force: [f64; 4] = std::array::from_fn(|ch| {
            let s = e[ch].1 + c.lambda[ch] * e[ch].0;
            let x = s / c.boundary[ch];
            let switching = match self.boundary {
                Boundary::Saturation => x.clamp(-1.0, 1.0),
                Boundary::Tanh => x.tanh(),
            };
            u_eq[ch] - inertia[ch] * c.k[ch] * switching
        });
        Command {
            mode: CornerMode::Force,
            corners: self.allocator.corners([force[0], force[1], force[2]]),
            seat: force[SEAT],
        }
    }

    fn reset(&mut self) {}
}
