//! `plant-emulator`: the car on a bus.
//!
//! The 8-DOF nonlinear full-car model with a passenger seat ([`model`]), its parameters
//! ([`params`], a documented TOML file), roads ([`road`]), suspension devices and their
//! watchdog ([`actuator`]), fixed-step RK4 integration ([`sim`]), the linearisation and modal
//! analysis ([`linear`], [`modes`]) and the paper's performance indices ([`metrics`]). The
//! maths does no I/O; the binary wraps it.

pub mod actuator;
pub mod arming;
pub mod frames;
pub mod helper_thread;
pub mod linear;
pub mod metrics;
pub mod model;
pub mod modes;
pub mod node;
pub mod params;
pub mod road;
pub mod runtime;
pub mod secured_commands;
pub mod sensor_faults;
pub mod sensor_noise;
pub mod sensors;
pub mod sim;
pub mod states_csv;
mod statics;
pub mod whole_lines;
pub mod wire_faults;
pub mod wk;

pub use model::{Car, Corner, DeviceForces, State};
pub use params::CarParams;
