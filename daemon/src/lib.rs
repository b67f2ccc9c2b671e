//! `suspd`, the active suspension controller daemon.
//!
//! It reads the chassis STATE (or SENSOR) frames of `suspension.dbc` from a CAN bus, runs a
//! control law once per cycle and writes the actuator COMMAND frames. The control laws and
//! the real-time runtime are built on the [`suspension_dbc`] codec and the [`canbus`]
//! transports; this crate currently holds the shared contract only.

pub use canbus;
pub use suspension_dbc;
