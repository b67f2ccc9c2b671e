//! suspd's design model of the car is the plant's linearisation at nominal parameters, and
//! the LQR it designs stabilises it.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use plant_emulator::linear::LinearModel;
use plant_emulator::{Car, CarParams};
use suspd::design_model::DesignModel;
use suspd::Vehicle;

#[test]
fn the_controllers_design_model_matches_the_plants_linearisation() {
    // The plant's linear slopes include strut friction; the design model has none.
    let mut params = CarParams::default();
    params.suspension.coulomb_friction = 0.0;
    let plant = LinearModel::of(&Car::new(params));
    let (a, b) = (plant.state_matrix(), plant.input_matrix());
    let design = DesignModel::of(&Vehicle::default());
    let mut worst: f64 = 0.0;
    for i in 0..16 {
        for j in 0..16 {
            worst = worst.max((design.a[(i, j)] - a[(i, j)]).abs() / a.amax());
        }
        for j in 0..5 {
            worst = worst.max((design.b[(i, j)] - b[(i, j)]).abs() / b.amax());
        }
    }
    assert!(worst < 1e-12, "relative difference {worst}");
}

#[test]
fn the_lqr_gain_stabilises_the_design_model() {
    let vehicle = Vehicle::default();
    let dt = 0.002;
    let k = suspd::laws::lqr::gain(&Default::default(), &vehicle, dt).unwrap();
    let (a, b) = suspd::laws::lqr::augmented_model(&vehicle);
    let closed = a - b * k;
    let eig = nalgebra::DMatrix::from_fn(21, 21, |i, j| closed[(i, j)]).complex_eigenvalues();
    let worst = eig.iter().map(|l| l.re).fold(f64::MIN, f64::max);
    eprintln!("largest real part of the closed loop: {worst}");
    assert!(worst < 0.0);
}
