//! No active force: the car rides on its passive springs and dampers.

use super::{ControlLaw, LawName};
use crate::measurement::{Command, Measurement};

/// The passive baseline.
#[derive(Debug, Clone, Copy, Default)]
pub struct Passive;

impl ControlLaw for Passive {
    fn name(&self) -> LawName {
        LawName::Passive
    }

    fn step(&mut self, _: &Measurement, _: f64) -> Command {
        Command::ZERO_FORCE
    }

    fn reset(&mut self) {}
}
