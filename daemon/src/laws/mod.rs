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

/// The laws, by the names `--controller` takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LawName {
    /// Zero active force.
    Passive,
    /// Clipped continuous skyhook on variable dampers.
    SemiActive,
    /// Active skyhook.
    Skyhook,
    /// PID per channel.
    Pid,
    /// Sliding mode, saturation boundary layer.
    SmcSat,
    /// Sliding mode, tanh boundary layer.
    SmcTanh,
    /// LQR on the linear design model.
    Lqr,
    /// Adaptive neuro-fuzzy sliding mode (the paper's law).
    Anfsmc,
    /// ANFSMC with adaptation off.
    AnfsmcFixed,
}

impl LawName {
    /// Every law, in table order.
    pub const ALL: [LawName; 9] = [
        LawName::Passive,
        LawName::SemiActive,
        LawName::Skyhook,
        LawName::Pid,
        LawName::SmcSat,
        LawName::SmcTanh,
        LawName::Lqr,
        LawName::Anfsmc,
        LawName::AnfsmcFixed,
    ];

    /// The name users type.
    pub const fn as_str(self) -> &'static str {
        match self {
            LawName::Passive => "passive",
            LawName::SemiActive => "semi-active",
            LawName::Skyhook => "skyhook",
            LawName::Pid => "pid",
            LawName::SmcSat => "smc-sat",
            LawName::SmcTanh => "smc-tanh",
            LawName::Lqr => "lqr",
            LawName::Anfsmc => "anfsmc",
            LawName::AnfsmcFixed => "anfsmc-fixed",
        }
    }

    /// The heartbeat's CONTROL_LAW value.
    pub fn wire_value(self) -> suspension_dbc::ControlLaw {
        use suspension_dbc::ControlLaw as W;
        match self {
            LawName::Passive => W::Passive,
            LawName::SemiActive => W::SemiActive,
            LawName::Skyhook => W::Skyhook,
            LawName::Pid => W::Pid,
            LawName::SmcSat => W::SmcSat,
            LawName::SmcTanh => W::SmcTanh,
            LawName::Lqr => W::Lqr,
            LawName::Anfsmc => W::Anfsmc,
            LawName::AnfsmcFixed => W::AnfsmcFixed,
        }
    }
}

impl std::fmt::Display for LawName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An unknown law name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown controller {0:?}; expected one of passive, semi-active, skyhook, pid, smc-sat, smc-tanh, lqr, anfsmc, anfsmc-fixed")]
pub struct UnknownLaw(pub String);

impl std::str::FromStr for LawName {
    type Err = UnknownLaw;

    fn from_str(s: &str) -> Result<Self, UnknownLaw> {
        LawName::ALL
            .iter()
            .copied()
            .find(|l| l.as_str() == s)
            .ok_or_else(|| UnknownLaw(s.to_string()))
    }
}

/// Builds a law for a vehicle at control period `dt`; active laws come saturated and
/// rate-limited.
pub fn build(
    name: LawName,
    config: &LawConfig,
    vehicle: &Vehicle,
    dt: f64,
) -> Result<Box<dyn ControlLaw>, lqr::LqrDesignError> {
    use limits::Limited;
    Ok(match name {
        LawName::Passive => Box::new(passive::Passive),
        LawName::SemiActive => Box::new(semi_active::SemiActive::new(&config.semi_active, vehicle)),
        LawName::Skyhook => Box::new(Limited::new(
            skyhook::Skyhook::new(&config.skyhook, vehicle),
            vehicle,
            dt,
        )),
        LawName::Pid => Box::new(Limited::new(
            pid::Pid::new(&config.pid, vehicle),
            vehicle,
            dt,
        )),
        LawName::SmcSat => Box::new(Limited::new(
            smc::Smc::new(&config.smc, vehicle, smc::Boundary::Saturation),
            vehicle,
            dt,
        )),
        LawName::SmcTanh => Box::new(Limited::new(
            smc::Smc::new(&config.smc, vehicle, smc::Boundary::Tanh),
            vehicle,
            dt,
        )),
        LawName::Lqr => Box::new(Limited::new(
            lqr::Lqr::new(&config.lqr, vehicle, dt)?,
            vehicle,
            dt,
        )),
        LawName::Anfsmc => Box::new(Limited::new(
            anfsmc::Anfsmc::new(&config.anfsmc, vehicle, true),
            vehicle,
            dt,
        )),
        LawName::AnfsmcFixed => Box::new(Limited::new(
            anfsmc::Anfsmc::new(&config.anfsmc, vehicle, false),
            vehicle,
            dt,
        )),
    })
}
