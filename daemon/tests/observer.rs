//! The observer's design: every gain of the default configuration exists and is stable, the
//! Riccati solution satisfies its equation, the sets it may fall back to are the ones whose
//! remaining sensors still observe the car, and bad configurations are one clear error.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use nalgebra::SMatrix;
use suspd::observer::gains::{gain, GainSet};
use suspd::observer::model::{sensor, DiscreteModel, NX, NY};
use suspd::observer::riccati::filter_covariance;
use suspd::observer::{Observer, ObserverConfig, ObserverError, TABLE_SPEEDS};
use suspd::Vehicle;

const DT: f64 = 0.002;

/// An upper bound on ρ(M) from Gelfand's formula: ‖M^n‖^(1/n) for n = 2²⁴ cycles (9 h at
/// 500 Hz), by repeated squaring (rescaled, so nothing overflows). The states are scaled
/// to their error σ first (a similarity, so ρ is the same), which keeps the bound tight.
fn spectral_radius(m: &SMatrix<f64, NX, NX>, sigma: &[f64; NX]) -> f64 {
    let scale = |i: usize| if sigma[i] > 0.0 { sigma[i] } else { 1.0 };
    let mut power = SMatrix::<f64, NX, NX>::from_fn(|i, j| m[(i, j)] * scale(j) / scale(i));
    let mut log_scale = 0.0;
    for _ in 0..24 {
        power = power * power;
        log_scale *= 2.0;
        let norm = power.norm();
        if norm == 0.0 {
            return 0.0;
        }
        power /= norm;
        log_scale += norm.ln();
    }
    (log_scale / f64::from(1u32 << 24)).exp()
}

#[test]
fn the_riccati_solution_satisfies_its_equation_at_every_table_speed() {
    for speed in TABLE_SPEEDS {
        let m = DiscreteModel::new(&Vehicle::default(), &ObserverConfig::default(), speed, DT);
        // Solved on the decorrelated model, as the gains are...
        let r_inv = m.r.try_inverse().unwrap();
        let phi = m.phi - m.s * r_inv * m.c;
        let q = m.qd - m.s * r_inv * m.s.transpose();
        let g = m.c.transpose() * r_inv * m.c;
        let p = filter_covariance(&phi, &g, &q).unwrap();
        // ...it solves the equation with the noises correlated:
        // P = Φ P Φᵀ + Qd − (Φ P Cᵀ + S)(C P Cᵀ + R)⁻¹(Φ P Cᵀ + S)ᵀ.
        let innovation = m.c * p * m.c.transpose() + m.r;
        let cross = m.phi * p * m.c.transpose() + m.s;
        let rhs = m.phi * p * m.phi.transpose() + m.qd
            - cross * innovation.try_inverse().unwrap() * cross.transpose();
        let residual = (rhs - p).norm() / p.norm();
        assert!(
            residual < 1e-9,
            "{speed} m/s: relative residual {residual:e}"
        );
    }
}

#[test]
fn every_gain_of_the_default_configuration_gives_a_stable_filter() {
    for speed in TABLE_SPEEDS {
        let m = DiscreteModel::new(&Vehicle::default(), &ObserverConfig::default(), speed, DT);
        let set = GainSet::new(&m).unwrap();
        for (name, g) in std::iter::once(("all", Some(&set.all))).chain(
            set.without
                .iter()
                .enumerate()
                .map(|(i, g)| (sensor::NAMES[i], g.as_ref())),
        ) {
            let Some(g) = g else { continue };
            // The prior's error evolves as e' = (Φ − (Φ K + L) C) e.
            let closed = m.phi - (m.phi * g.k + g.l) * m.c;
            let rho = spectral_radius(&closed, &g.state_sigma);
            assert!(rho < 1.0, "{speed} m/s, {name}: spectral radius {rho}");
        }
    }
}

#[test]
fn no_sensor_of_the_default_car_can_be_left_out() {
    // Each ride height and the seat deflection sensor are the only measure of their static
    // deflection (a slow force and an offset look alike to the rest), the body
    // accelerometer of the body's heave, each gyro of its rate. Each accelerometer is what
    // its mass's velocity is integrated from: without a hub accelerometer its wheel's rate
    // is known about 4 times worse, without the seat's the seat's rate 8 times, past the
    // 3 times a set may lose.
    let m = DiscreteModel::new(&Vehicle::default(), &ObserverConfig::default(), 20.0, DT);
    let set = GainSet::new(&m).unwrap();
    let can_go: Vec<&str> = (0..NY)
        .filter(|&i| set.without[i].is_some())
        .map(|i| sensor::NAMES[i])
        .collect();
    assert_eq!(can_go, Vec::<&str>::new());
    for (i, rate) in [(sensor::HUB, 8), (sensor::SEAT_ACCEL, 12)] {
        let mut used = m.fitted;
        used[i] = false;
        let without = gain(&m, &used).unwrap();
        let ratio = without.state_sigma[rate] / set.all.state_sigma[rate];
        assert!(ratio > 3.0, "{}: {ratio}", sensor::NAMES[i]);
    }
}

#[test]
fn a_gain_leaves_out_what_its_set_leaves_out() {
    let m = DiscreteModel::new(&Vehicle::default(), &ObserverConfig::default(), 20.0, DT);
    let mut used = [true; NY];
    used[sensor::HUB + 2] = false;
    let g = gain(&m, &used).unwrap();
    assert!(g.k.column(sensor::HUB + 2).iter().all(|v| *v == 0.0));
    assert!(g.k.column(sensor::HUB + 1).iter().any(|v| *v != 0.0));
}

#[test]
fn a_car_without_seat_has_no_seat_sensors_and_still_a_gain() {
    let vehicle = Vehicle {
        seat_mass: 0.0,
        ..Vehicle::default()
    };
    let m = DiscreteModel::new(&vehicle, &ObserverConfig::default(), 20.0, DT);
    assert!(!m.fitted[sensor::SEAT_ACCEL] && !m.fitted[sensor::SEAT_DEFLECTION]);
    Observer::new(&ObserverConfig::default(), &vehicle, DT).unwrap();
}

#[test]
fn a_bad_configuration_is_one_line_naming_the_key() {
    let cases: Vec<(ObserverConfig, &str)> = vec![
        (
            ObserverConfig {
                gyro_noise: 0.0,
                ..Default::default()
            },
            "observer.gyro_noise = 0: must be a finite number above zero",
        ),
        (
            ObserverConfig {
                road_roughness: -1.0,
                ..Default::default()
            },
            "observer.road_roughness = -1: must be a finite number above zero",
        ),
        (
            ObserverConfig {
                unmodelled_force: f64::NAN,
                ..Default::default()
            },
            "observer.unmodelled_force = NaN",
        ),
        (
            ObserverConfig {
                chi2_window: 0,
                ..Default::default()
            },
            "observer.chi2_window = 0: must lie in 1..=1000 cycles",
        ),
        (
            ObserverConfig {
                parity_threshold: 0.0,
                ..Default::default()
            },
            "observer.parity_threshold = 0: must be a finite number above zero",
        ),
        (
            ObserverConfig {
                parity_stretch_cycles: 0,
                ..Default::default()
            },
            "observer.parity_stretch_cycles = 0: must lie in 1..=1000 cycles",
        ),
        (
            ObserverConfig {
                seat_accel_spread_time: -1.0,
                ..Default::default()
            },
            "observer.seat_accel_spread_time = -1: must be a finite number, zero or above",
        ),
        (
            ObserverConfig {
                parity_sampling_over_usual: 0.5,
                ..Default::default()
            },
            "observer.parity_sampling_over_usual = 0.5: must be a finite number, 1 or above",
        ),
        (
            ObserverConfig {
                position_high_pass: -0.2,
                ..Default::default()
            },
            "observer.position_high_pass = -0.2: must be a finite number, zero or above",
        ),
        (
            ObserverConfig {
                sensors: vec!["ride_fl".into(), "lidar".into()],
                ..Default::default()
            },
            "observer.sensors: no sensor \"lidar\"",
        ),
        (
            // Gyros alone see no deflection and no heave: the Riccati iteration diverges.
            ObserverConfig {
                sensors: vec!["pitch_rate".into(), "roll_rate".into()],
                ..Default::default()
            },
            "the Riccati iteration did not converge: these sensors and noise figures cannot observe the car",
        ),
    ];
    for (config, says) in cases {
        let e: ObserverError = Observer::new(&config, &Vehicle::default(), DT).unwrap_err();
        let text = e.to_string();
        assert!(text.contains(says), "{text}");
        assert!(!text.contains('\n'), "{text}");
    }
    Observer::new(&ObserverConfig::default(), &Vehicle::default(), DT).unwrap();
}

#[test]
fn the_gains_follow_the_speed_to_the_nearest_table_entry() {
    let mut o = Observer::new(&ObserverConfig::default(), &Vehicle::default(), DT).unwrap();
    assert_eq!(o.design_speed(), 20.0);
    for (speed, design) in [
        (0.0, 5.0),
        (12.4, 10.0),
        (12.6, 15.0),
        (33.0, 30.0),
        (90.0, 40.0),
    ] {
        o.set_speed(speed);
        assert_eq!(o.design_speed(), design, "{speed} m/s");
    }
    o.set_speed(f64::NAN);
    assert_eq!(o.design_speed(), 40.0, "a non-finite speed changes nothing");
}
