//! `suspd`, the active suspension controller daemon.
//!
//! It reads the chassis STATE frames of `suspension.dbc` from a CAN bus, runs a control law
//! once per cycle and writes the actuator COMMAND frames.
//!
//! - [`laws`]: the control laws (pure code: passive, semi-active, skyhook, PID, SMC, LQR,
//!   ANFSMC), allocation to the corners, saturation and rate limits.
//! - [`vehicle`] and [`design_model`]: the controller's nominal model of the car.
//! - [`frames`]: STATE frames in, COMMAND frames out, through the generated codec and E2E.
//! - [`observer`]: the SENSOR group into the state the laws read; [`estimate_log`] its rows.

pub mod alloc_count;
pub mod bus_faults;
pub mod config;
pub mod controller;
pub mod design_model;
pub mod estimate_log;
pub mod frames;
pub mod laws;
pub mod measurement;
pub mod observer;
pub mod relative_state;
pub mod runtime;
pub mod secured_commands;
pub mod vehicle;

pub use measurement::{Command, CornerMode, Measurement};
pub use vehicle::Vehicle;
