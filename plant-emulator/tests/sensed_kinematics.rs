//! What the sensors read is the motion the plant makes: under an actuator force that changes
//! every cycle, the sampled accelerations' double integral is the sampled positions' second
//! difference, to the sampling rule's error (the kinematic relations suspd's parity test
//! checks).

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use plant_emulator::actuator::{ActuatorCommand, CornerMode};
use plant_emulator::model::{HEAVE, WHEEL};
use plant_emulator::road::{Drive, RoadSpec};
use plant_emulator::sensors::{sense, Sensed};
use plant_emulator::sim::Simulation;
use plant_emulator::{Car, CarParams};

/// Control period and stretch of the relation (as suspd's parity test: 2 ms, 50 cycles).
const DT: f64 = 0.002;
const N: usize = 50;

/// For the front-left wheel and the body: the largest gap, m, between the sampled second
/// difference of its position over stretches of N cycles and the triangle-weighted sum of
/// its sampled accelerations, and the largest second difference.
fn largest_gaps(seconds: f64) -> [(f64, f64); 2] {
    let params = CarParams::default();
    let g = &params.geometry;
    let road = "sine:1:0"
        .parse::<RoadSpec>()
        .unwrap()
        .build(
            Drive {
                speed: 20.0,
                duration: seconds,
                seed: 1,
            },
            g.cg_to_front_axle + g.cg_to_rear_axle,
        )
        .unwrap();
    let mut sim = Simulation::new(Car::new(params), road);
    let mut samples: Vec<(f64, f64, Sensed)> = Vec::new();
    let mut largest = [(0.0f64, 0.0f64); 2];
    for k in 0..(seconds / DT).round() as usize {
        let x = sim.state();
        samples.push((x[WHEEL], x[HEAVE], sense(&sim)));
        if samples.len() > 2 * N {
            let at = |lag: usize| &samples[samples.len() - 1 - lag];
            let second =
                |f: fn(&(f64, f64, Sensed)) -> f64| f(at(0)) - 2.0 * f(at(N)) + f(at(2 * N));
            let triangle = |f: fn(&(f64, f64, Sensed)) -> f64| {
                DT * DT
                    * (1..2 * N)
                        .map(|lag| (N - lag.abs_diff(N)) as f64 * f(at(lag)))
                        .sum::<f64>()
            };
            let wheel = second(|s| s.0);
            let body = second(|s| s.1);
            let gaps = [
                (wheel - triangle(|s| s.2.hub_accel[0]), wheel),
                (body - triangle(|s| s.2.body_accel), body),
            ];
            for ((gap, motion), (g, m)) in largest.iter_mut().zip(gaps) {
                *gap = gap.max(g.abs());
                *motion = motion.max(m.abs());
            }
        }
        // A force that the actuator chases and that changes every cycle: a 7 Hz sine of
        // 2 kN at the front left, with a 20 Hz one of 300 N at the seat.
        let t = k as f64 * DT;
        let mut corners = [0.0; 4];
        corners[0] = 2000.0 * (2.0 * std::f64::consts::PI * 7.0 * t).sin();
        sim.command(ActuatorCommand {
            mode: CornerMode::Force,
            corners,
            seat: 300.0 * (2.0 * std::f64::consts::PI * 20.0 * t).sin(),
        });
        sim.run_until(sim.time() + DT);
    }
    largest
}

#[test]
fn the_sampled_accelerations_integrate_to_the_sampled_motion_under_a_moving_force() {
    // The sums' error on a force that moves continuously is about 1 % of the motion here; a
    // force held over each plant step at its end value reaches the motion half a step
    // before the sampled accelerations show it (11 % at the wheel, 1.3 % at the body).
    for ((gap, motion), name) in largest_gaps(3.0).into_iter().zip(["wheel", "body"]) {
        eprintln!(
            "{name}: largest gap {:.4} mm, second difference up to {:.2} mm",
            gap * 1e3,
            motion * 1e3
        );
        assert!(gap < 0.02 * motion, "{name}: {gap} m of {motion} m");
    }
}
