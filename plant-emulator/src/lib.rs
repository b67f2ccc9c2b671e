//! `plant-emulator`, the car on a bus: the 8-DOF nonlinear full-car model with a passenger
//! seat, driven over a road profile, talking to `suspd` only through the frames of
//! `suspension.dbc`. The model is built on the [`suspension_dbc`] codec and the [`canbus`]
//! transports; this crate currently holds the shared contract only.

pub use canbus;
pub use suspension_dbc;
