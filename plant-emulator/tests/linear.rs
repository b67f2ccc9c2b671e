//! The linearisation and the modes: against a finite-difference Jacobian of the nonlinear
//! model, the expected frequency bands, and a closed-form result.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use plant_emulator::linear::LinearModel;
use plant_emulator::model::{DeviceForces, STATES};
use plant_emulator::modes::modes;
use plant_emulator::{Car, CarParams};

fn finite_difference_jacobian(car: &Car) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let h = 1e-6;
    let eval = |x: &[f64; STATES], u: [f64; 5]| {
        let devices = DeviceForces {
            corner_force: [u[0], u[1], u[2], u[3]],
            variable_damping: None,
            seat_force: u[4],
        };
        car.derivative(x, &[0.0; 4], &devices).0
    };
    let mut a = vec![vec![0.0; STATES]; STATES];
    for j in 0..STATES {
        let (mut xp, mut xm) = ([0.0; STATES], [0.0; STATES]);
        xp[j] = h;
        xm[j] = -h;
        let (fp, fm) = (eval(&xp, [0.0; 5]), eval(&xm, [0.0; 5]));
        for i in 0..STATES {
            a[i][j] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    let mut b = vec![vec![0.0; 5]; STATES];
    for j in 0..5 {
        let (mut up, mut um) = ([0.0; 5], [0.0; 5]);
        up[j] = 1.0;
        um[j] = -1.0;
        let (fp, fm) = (eval(&[0.0; STATES], up), eval(&[0.0; STATES], um));
        for i in 0..STATES {
            b[i][j] = (fp[i] - fm[i]) / 2.0;
        }
    }
    (a, b)
}

fn relative_error(analytic: &nalgebra::DMatrix<f64>, numeric: &[Vec<f64>]) -> f64 {
    let mut diff = 0.0f64;
    let mut scale = 0.0f64;
    for (i, row) in numeric.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            diff = diff.max((analytic[(i, j)] - v).abs());
            scale = scale.max(v.abs());
        }
    }
    diff / scale
}

#[test]
fn the_linearisation_matches_a_finite_difference_jacobian_of_the_nonlinear_model() {
    let car = Car::new(CarParams::default());
    let model = LinearModel::of(&car);
    assert_eq!(model.dof_count(), 8);
    let (a, b) = finite_difference_jacobian(&car);
    let ea = relative_error(&model.state_matrix(), &a);
    let eb = relative_error(&model.input_matrix(), &b);
    eprintln!("relative error: A {ea:.2e}, B {eb:.2e}");
    assert!(ea < 1e-5 && eb < 1e-5);
}

#[test]
fn default_modes_lie_in_their_bands() {
    let list = modes(&Car::new(CarParams::default()));
    for m in &list {
        eprintln!("{:>7.3} Hz  zeta {:.3}  {}", m.hz, m.zeta, m.label);
    }
    let of = |label: &str| {
        list.iter()
            .filter(|m| m.label == label)
            .map(|m| m.hz)
            .collect::<Vec<_>>()
    };
    for body in ["heave", "pitch", "roll"] {
        let hz = of(body);
        assert_eq!(hz.len(), 1, "{body}: {hz:?}");
        assert!((0.8..=2.0).contains(&hz[0]), "{body} at {} Hz", hz[0]);
    }
    let seat = of("seat");
    assert!(
        seat.len() == 1 && (1.5..=3.0).contains(&seat[0]),
        "seat {seat:?}"
    );
    let hops: Vec<f64> = list
        .iter()
        .filter(|m| m.label.starts_with("wheel-hop"))
        .map(|m| m.hz)
        .collect();
    assert_eq!(hops.len(), 4);
    assert!(hops.iter().all(|hz| (8.0..=20.0).contains(hz)), "{hops:?}");
    assert_eq!(list.len(), 8);
}

/// Two-mass chain M on k on m on kt: the closed-form natural frequencies, Hz.
fn two_mass_frequencies(big: f64, k: f64, small: f64, kt: f64) -> (f64, f64) {
    // det([[k - M w2, -k], [-k, k + kt - m w2]]) = 0, a quadratic in w2.
    let a = big * small;
    let b = -(big * (k + kt) + small * k);
    let c = k * kt;
    let root = (b * b - 4.0 * a * c).sqrt();
    let w2 = [(-b - root) / (2.0 * a), (-b + root) / (2.0 * a)];
    let hz = |w2: f64| w2.sqrt() / (2.0 * std::f64::consts::PI);
    (hz(w2[0]), hz(w2[1]))
}

#[test]
fn a_symmetric_seatless_linear_car_has_the_closed_form_quarter_car_frequencies() {
    // Symmetric car (a = b, left = right, equal corners), no seat, linear and undamped:
    // heave, pitch and roll decouple, each a two-mass chain of the body's share on the
    // spring on the wheel on the tyre; the diagonal "warp" mode leaves the body at rest.
    let mut p = CarParams::default().linear_elements();
    p.seat.enabled = false;
    p.geometry.cg_to_front_axle = 1.3;
    p.geometry.cg_to_rear_axle = 1.3;
    p.geometry.cg_to_left_wheels = 0.75;
    p.geometry.cg_to_right_wheels = 0.75;
    p.suspension.front_stiffness = 16000.0;
    p.suspension.rear_stiffness = 16000.0;
    p.wheels.front_mass = 35.0;
    p.wheels.rear_mass = 35.0;
    p.suspension.damping = 0.0;
    let (k, kt, m) = (16000.0, p.wheels.tyre_stiffness, 35.0);
    let (mass, ip, ir, a, w) = (
        p.body.mass,
        p.body.pitch_inertia,
        p.body.roll_inertia,
        1.3,
        0.75,
    );
    let car = Car::new(p);
    let mut got: Vec<f64> = modes(&car).iter().map(|m| m.hz).collect();
    got.sort_by(f64::total_cmp);
    let heave = two_mass_frequencies(mass / 4.0, k, m, kt);
    let pitch = two_mass_frequencies(ip / (4.0 * a * a), k, m, kt);
    let roll = two_mass_frequencies(ir / (4.0 * w * w), k, m, kt);
    let warp = ((k + kt) / m).sqrt() / (2.0 * std::f64::consts::PI);
    let mut want = vec![heave.0, heave.1, pitch.0, pitch.1, roll.0, roll.1, warp];
    want.sort_by(f64::total_cmp);
    eprintln!("closed form {want:.4?}\nmodel       {got:.4?}");
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() / w < 0.01, "{g} Hz vs closed form {w} Hz");
    }
}
