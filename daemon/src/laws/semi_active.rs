//! Semi-active: continuous skyhook clipped to what a variable damper can do.
//!
//! The ideal skyhook force at a corner is −c_sky·v_body. A damper only makes −c·v_rel with
//! c in [c_min, c_max], so it can only dissipate: where v_body and v_rel share a sign it is
//! asked for c = c_sky·v_body/v_rel, clipped; elsewhere it goes soft (c_min).

use super::channels::deflections;
use super::config::SemiActiveConfig;
use super::{ControlLaw, LawName};
use crate::measurement::{Command, CornerMode, Measurement};
use crate::vehicle::Vehicle;

/// Clipped continuous skyhook.
#[derive(Debug, Clone)]
pub struct SemiActive {
    sky: f64,
    range: (f64, f64),
    soft_rebound: f64,
    vehicle: Vehicle,
}

impl SemiActive {
    /// For a vehicle.
    pub fn new(config: &SemiActiveConfig, vehicle: &Vehicle) -> Self {
        let clip = |c: f64| c.clamp(vehicle.min_damping, vehicle.max_damping);
        SemiActive {
            sky: config.skyhook_damping,
            range: (clip(config.soft_damping), vehicle.max_damping),
            soft_rebound: clip(config.soft_rebound_damping),
            vehicle: vehicle.clone(),
        }
    }
}

impl ControlLaw for SemiActive {
    fn name(&self) -> LawName {
        LawName::SemiActive
    }

    fn step(&mut self, m: &Measurement, _: f64) -> Command {
        let (_, rel) = deflections(&self.vehicle, m);
        let (bump_soft, hi) = self.range;
        let mut corners = [bump_soft; 4];
        for (i, c) in corners.iter_mut().enumerate() {
            let v_body = rel[i] + m.wheel_rate[i];
            let v_rel = rel[i];
            let lo = if v_rel > 0.0 {
                self.soft_rebound
            } else {
                bump_soft
            };
            *c = if v_body * v_rel <= 0.0 {
                lo
            } else if v_rel.abs() < 1e-9 {
                hi
            } else {
                (self.sky * v_body / v_rel).clamp(lo, hi)
            };
        }
        Command {
            mode: CornerMode::Damping,
            corners,
            seat: 0.0,
        }
    }

    fn reset(&mut self) {}
}
