//! Control laws: pure code that turns this cycle's measurement into actuator commands.
//!
//! Every law implements [`ControlLaw`]. Active laws compute generalised forces for the body
//! channels (heave force, pitch and roll moments) and a seat force; [`allocation`] spreads
//! the body channels over the four corners, and [`limits`] saturates and rate-limits every
//! force to the actuators' limits. The semi-active law commands damping coefficients instead.

pub mod allocation;
pub mod anfsmc;
pub mod channels;
pub mod config;
pub mod limits;
pub mod lqr;
pub mod passive;
pub mod pid;
pub mod semi_active;
pub mod shipped;
pub mod skyhook;
pub mod smc;

use crate::measurement::{Command, Measurement};
use crate::vehicle::Vehicle;
pub use config::LawConfig;

/// A control law.
pub trait ControlLaw: Send + std::fmt::Debug {
    /// Which law this is.
    fn name(&self) -> LawName;
    /// The command for this cycle's measurement, `dt` seconds after the last.
    fn step(&mut self, measurement: &Measurement, dt: f64) -> Command;
    /// Forgets integrators, filters and adaptation, as at start-up.
    fn reset(&mut self);
    /// For adaptive laws: whether every adapted parameter is finite and within its bounds.
    fn adaptation_within_bounds(&self) -> Option<bool> {
        None
    }
}

/// The laws: the heartbeat's `CONTROL_LAW` table, named on command lines and in config files
/// by its labels in lower case with dashes (`semi-active`, `smc-sat`, `anfsmc-fixed`).
pub use suspension_dbc::ControlLaw as LawName;

/// A name that is not a law.
pub use suspension_dbc::UnknownValue as UnknownLaw;

/// A law that cannot be made for this vehicle and these gains.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The LQR design did not converge.
    #[error(transparent)]
    Lqr(#[from] lqr::LqrDesignError),
    /// The corners cannot carry the body channels apart.
    #[error(transparent)]
    Geometry(#[from] allocation::SingularGeometry),
}

/// Builds a law for a vehicle at control period `dt`; active laws come saturated and
/// rate-limited.
pub fn build(
    name: LawName,
    config: &LawConfig,
    vehicle: &Vehicle,
    dt: f64,
) -> Result<Box<dyn ControlLaw>, BuildError> {
    use limits::Limited;
    Ok(match name {
        LawName::Passive => Box::new(passive::Passive),
        LawName::SemiActive => Box::new(semi_active::SemiActive::new(&config.semi_active, vehicle)),
        LawName::Skyhook => Box::new(Limited::new(
            skyhook::Skyhook::new(&config.skyhook, vehicle)?,
            vehicle,
            dt,
        )),
        LawName::Pid => Box::new(Limited::new(
            pid::Pid::new(&config.pid, vehicle)?,
            vehicle,
            dt,
        )),
        LawName::SmcSat => Box::new(Limited::new(
            smc::Smc::new(&config.smc, vehicle, smc::Boundary::Saturation)?,
            vehicle,
            dt,
        )),
        LawName::SmcTanh => Box::new(Limited::new(
            smc::Smc::new(&config.smc, vehicle, smc::Boundary::Tanh)?,
            vehicle,
            dt,
        )),
        LawName::Lqr => Box::new(Limited::new(
            lqr::Lqr::new(&config.lqr, vehicle, dt)?,
            vehicle,
            dt,
        )),
        LawName::Anfsmc | LawName::AnfsmcFixed => Box::new(Limited::new(
            anfsmc::Anfsmc::printed(&config.anfsmc, vehicle, name == LawName::Anfsmc)?,
            vehicle,
            dt,
        )),
        LawName::AnfsmcEq | LawName::AnfsmcEqFixed => Box::new(Limited::new(
            anfsmc::Anfsmc::new(
                &config.anfsmc_eq.network,
                anfsmc::Form::OnEquivalentControl(config.anfsmc_eq.equivalent.clone()),
                vehicle,
                name == LawName::AnfsmcEq,
            )?,
            vehicle,
            dt,
        )),
    })
}
