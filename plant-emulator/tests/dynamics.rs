//! The nonlinear model's dynamics: equilibrium, energy, RK4 order, tyre lift-off.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use plant_emulator::model::{DeviceForces, DOF, HEAVE, PITCH, ROLL, SEAT, STATES};
use plant_emulator::road::{Drive, Road, RoadSpec};
use plant_emulator::sim::{rk4_step, Simulation};
use plant_emulator::{Car, CarParams};

fn road(spec: &str, car: &Car, duration: f64) -> Box<dyn Road> {
    let g = &car.params().geometry;
    spec.parse::<RoadSpec>()
        .unwrap()
        .build(
            Drive {
                speed: 20.0,
                duration,
                seed: 1,
            },
            g.cg_to_front_axle + g.cg_to_rear_axle,
        )
        .unwrap()
}

#[test]
fn a_car_at_equilibrium_on_a_flat_road_stays_there() {
    let car = Car::new(CarParams::default());
    let mut sim = Simulation::new(car.clone(), road("sine:1:0", &car, 10.0));
    let mut worst = 0.0f64;
    while sim.time() < 10.0 {
        sim.step();
        worst = sim.state().iter().fold(worst, |w, x| w.max(x.abs()));
    }
    assert!(worst < 1e-9, "largest state {worst}");
    assert!((sim.time() - 10.0).abs() < 1e-9);
}

fn displaced_start() -> plant_emulator::State {
    let mut x = [0.0; STATES];
    x[HEAVE] = 0.05;
    x[PITCH] = -0.02;
    x[ROLL] = 0.03;
    x[SEAT] = 0.06;
    x[0] = -0.01;
    x[3] = 0.02;
    x[DOF + HEAVE] = 0.3;
    x[DOF + ROLL] = -0.2;
    x[DOF + 1] = 0.5;
    x
}

#[test]
fn passive_motion_never_gains_energy() {
    for (name, params) in [
        ("nonlinear", CarParams::default()),
        ("linear", CarParams::default().linear_elements()),
    ] {
        let car = Car::new(params);
        let flat = road("sine:1:0", &car, 10.0);
        let mut x = displaced_start();
        let start = car.energy(&x, &[0.0; 4]);
        let h = car.params().simulation.plant_step;
        let mut worst_gain = f64::MIN;
        let mut e = start;
        for k in 0..5000 {
            x = rk4_step(
                &car,
                flat.as_ref(),
                &x,
                k as f64 * h,
                h,
                &DeviceForces::PASSIVE,
            );
            let next = car.energy(&x, &[0.0; 4]);
            worst_gain = worst_gain.max(next - e);
            e = next;
        }
        eprintln!("{name}: start {start:.3} J, after 5 s {e:.3e} J, largest one-step gain {worst_gain:.3e} J");
        assert!(
            worst_gain <= 1e-9 * start,
            "{name}: energy rose by {worst_gain} J in a step (start {start} J)"
        );
        assert!(e < 0.01 * start, "{name}: the dampers dissipate");
    }
}

#[test]
fn a_big_step_lifts_a_front_wheel_and_contact_force_never_goes_negative() {
    let car = Car::new(CarParams::default());
    let mut sim = Simulation::new(car.clone(), road("step:0.15:0.2", &car, 3.0));
    let mut lifted = [false; 4];
    let mut lowest = f64::MAX;
    while sim.time() < 3.0 {
        let report = sim.step();
        for (lifted, f) in lifted.iter_mut().zip(report.internals.contact_force) {
            lowest = lowest.min(f);
            *lifted |= f == 0.0;
        }
    }
    eprintln!("lift-off per wheel FL FR RL RR: {lifted:?}; lowest contact force {lowest} N");
    assert!(lifted[0] || lifted[1], "a front wheel leaves the road");
    assert!(lowest >= 0.0);
}

/// Final state after `t_end` at step `h`, car passive.
fn final_state(car: &Car, road: &dyn Road, h: f64, t_end: f64) -> plant_emulator::State {
    let steps = (t_end / h).round() as u64;
    let mut x = [0.0; STATES];
    for k in 0..steps {
        x = rk4_step(car, road, &x, k as f64 * h, h, &DeviceForces::PASSIVE);
    }
    x
}

fn error(a: &plant_emulator::State, b: &plant_emulator::State) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn rk4_converges_at_fourth_order_on_a_smooth_road() {
    // Smooth elements: no bump stops, no contact loss on a 2 cm, 2 Hz sine.
    let car = Car::new(CarParams::default());
    let sine = road("sine:2:0.02", &car, 2.0);
    let h = 0.004;
    let reference = final_state(&car, sine.as_ref(), h / 100.0, 2.0);
    let e1 = error(&final_state(&car, sine.as_ref(), h, 2.0), &reference);
    let e2 = error(&final_state(&car, sine.as_ref(), h / 2.0, 2.0), &reference);
    let ratio = e1 / e2;
    eprintln!("2 Hz sine: error {e1:.3e} at h = {h}, {e2:.3e} at h/2: ratio {ratio:.2}");
    assert!(
        (12.0..=20.0).contains(&ratio),
        "halving the step shrank the error {ratio}x"
    );
}

#[test]
fn rk4_order_on_the_paper_road() {
    // Observed on this machine over the first 3 s: error ratio 2.3 for h = 2 ms -> 1 ms, an
    // order of about 1.2. Fourth order is lost because the tyres leave the road over these
    // bumps (a kink in the tyre force, counted below) and each (1 - cos) bump has a jump in
    // its second derivative at both ends.
    let car = Car::new(CarParams::default());
    let bumps = road("paper-bumps", &car, 3.0);
    let h = 0.002;
    let reference = final_state(&car, bumps.as_ref(), h / 100.0, 3.0);
    let e1 = error(&final_state(&car, bumps.as_ref(), h, 3.0), &reference);
    let e2 = error(&final_state(&car, bumps.as_ref(), h / 2.0, 3.0), &reference);
    let order = (e1 / e2).log2();
    let mut sim = Simulation::new(car.clone(), road("paper-bumps", &car, 3.0));
    let mut airborne_steps = 0;
    while sim.time() < 3.0 {
        airborne_steps += sim
            .step()
            .internals
            .contact_force
            .iter()
            .filter(|f| **f == 0.0)
            .count();
    }
    eprintln!(
        "paper road: error {e1:.3e} at h = {h}, {e2:.3e} at h/2: ratio {:.2}, order {order:.2}; \
         wheel-steps off the ground at 1 ms: {airborne_steps}",
        e1 / e2
    );
    assert!(
        e2 < e1 && order > 1.0,
        "RK4 still converges on the paper road"
    );
}
