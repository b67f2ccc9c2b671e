//! The observer against the emulator's car and sensors (noise on) on a training road (ISO
//! 8608 class C, seed 1, 20 m/s; never a road the README reports): the estimate of every
//! state scored against the truth high-passed at the filter's road break, and the χ² tests.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use plant_emulator::actuator::ActuatorCommand;
use plant_emulator::road::{Drive, RoadSpec};
use plant_emulator::sensor_faults::FaultPlan;
use plant_emulator::sensor_noise::{SensorModel, SensorNoise};
use plant_emulator::sensors::{sense, Sensed};
use plant_emulator::sim::Simulation;
use plant_emulator::{Car, CarParams};
use suspd::laws::{self, LawConfig, LawName};
use suspd::observer::innovation::Change;
use suspd::observer::model::sensor;
use suspd::observer::{Observer, ObserverConfig, SensorReading};
use suspd::Vehicle;

const DT: f64 = 0.002;
const SPEED: f64 = 20.0;

fn reading(s: &Sensed) -> SensorReading {
    let mut y = [0.0; 13];
    y[0..4].copy_from_slice(&s.deflection);
    y[4..8].copy_from_slice(&s.hub_accel);
    y[8] = s.body_accel;
    y[9] = s.pitch_rate;
    y[10] = s.roll_rate;
    y[11] = s.seat_accel;
    y[12] = s.seat_deflection;
    y
}

/// The state indices of body heave rate, pitch rate, roll rate and seat rate.
const RATES: [(usize, &str); 4] = [
    (13, "heave rate"),
    (14, "pitch rate"),
    (15, "roll rate"),
    (12, "seat rate"),
];

/// The state indices of the seat, body heave, pitch and roll displacements.
const DISPLACEMENTS: [(usize, &str); 4] = [(4, "seat"), (5, "heave"), (6, "pitch"), (7, "roll")];

#[derive(Debug)]
struct Run {
    /// RMS of estimate minus high-passed truth, per state.
    error: [f64; 16],
    /// RMS of the high-passed truth, per state.
    truth: [f64; 16],
    /// RMS of estimated minus true suspension deflection, per corner.
    deflection_error: [f64; 4],
    /// (time, sensor) of every flag.
    flags: Vec<(f64, usize)>,
    /// Each sensor's largest χ² window sum.
    peak_sums: [f64; 13],
    /// The same in the 100 ms from t = 3 s (where the measurements' faults start).
    peak_sums_after_3_s: [f64; 13],
}

fn run(law: LawName, seconds: f64, fault: Option<&str>) -> Run {
    run_on(law, 1, seconds, fault)
}

fn run_on(law: LawName, seed: u64, seconds: f64, fault: Option<&str>) -> Run {
    run_with(
        law,
        RoadSpec::Iso8608('C'),
        seed,
        seconds,
        fault,
        SensorNoise::On,
    )
}

fn run_with(
    law: LawName,
    road: RoadSpec,
    seed: u64,
    seconds: f64,
    fault: Option<&str>,
    noise: SensorNoise,
) -> Run {
    let params = CarParams::default();
    let g = &params.geometry;
    let road = road
        .build(
            Drive {
                speed: SPEED,
                duration: seconds,
                seed,
            },
            g.cg_to_front_axle + g.cg_to_rear_axle,
        )
        .unwrap();
    let mut sim = Simulation::new(Car::new(params.clone()), road);
    let plan = FaultPlan::new(fault.iter().map(|f| f.parse().unwrap()).collect());
    let mut sensors = SensorModel::new(&params.sensors, noise, plan);
    let vehicle = Vehicle::default();
    // The measurements below take other settings from $OBSERVER_TOML (an `[observer]`
    // table's keys), to compare them.
    let base: ObserverConfig = std::env::var("OBSERVER_TOML")
        .map(|t| toml::from_str(&t).unwrap())
        .unwrap_or_default();
    let config = ObserverConfig {
        fallback_speed: SPEED,
        ..base
    };
    let mut observer = Observer::new(&config, &vehicle, DT).unwrap();
    let mut law = laws::build(law, &LawConfig::default(), &vehicle, DT).unwrap();
    // The filter's positions are relative to the road's slow mean: the truth is high-passed
    // at the same break (first order) before it is compared.
    let alpha = 1.0 / (1.0 + 2.0 * std::f64::consts::PI * config.road_break * SPEED * DT);
    let (mut high_passed, mut last) = ([0.0; 16], [0.0; 16]);
    let (mut sq_error, mut sq_truth, mut sq_deflection) = ([0.0; 16], [0.0; 16], [0.0; 4]);
    let mut flags = Vec::new();
    let mut peak_sums = [0.0f64; 13];
    let mut peak_sums_after_3_s = [0.0f64; 13];
    let mut n = 0.0;
    for k in 0..(seconds / DT).round() as usize {
        let ideal = sense(&sim);
        let estimate = observer.step(Some(&reading(&sensors.read(&ideal, sim.time()))));
        if let Change::Flagged(i) | Change::Frozen(i) = estimate.change {
            flags.push((sim.time(), i));
        }
        for (peak, sum) in peak_sums.iter_mut().zip(observer.chi2_sums()) {
            *peak = peak.max(*sum);
        }
        if (3.0..3.1).contains(&sim.time()) {
            for (peak, sum) in peak_sums_after_3_s.iter_mut().zip(observer.chi2_sums()) {
                *peak = peak.max(*sum);
            }
        }
        let command = law.step(&estimate.measurement, DT);
        observer.set_input(&command);
        sim.command(ActuatorCommand {
            mode: command.mode,
            corners: command.corners,
            seat: command.seat,
        });
        let truth = *sim.state();
        for i in 0..16 {
            high_passed[i] = alpha * (high_passed[i] + truth[i] - last[i]);
        }
        last = truth;
        // Scored after the first 2 s: the filter starts from a car at rest on a flat road.
        if k as f64 * DT >= 2.0 {
            let x = estimate.measurement.state_vector();
            for i in 0..16 {
                sq_error[i] += (x[i] - high_passed[i]).powi(2);
                sq_truth[i] += high_passed[i].powi(2);
            }
            for (c, sq) in sq_deflection.iter_mut().enumerate() {
                let g = suspd::design_model::corner_gradient(&vehicle, c);
                let estimated: f64 = (0..8).map(|j| g[j] * x[j]).sum();
                *sq += (estimated - ideal.deflection[c]).powi(2);
            }
            n += 1.0;
        }
        sim.run_until(sim.time() + DT);
    }
    Run {
        error: sq_error.map(|v| (v / n).sqrt()),
        truth: sq_truth.map(|v| (v / n).sqrt()),
        deflection_error: sq_deflection.map(|v| (v / n).sqrt()),
        flags,
        peak_sums,
        peak_sums_after_3_s,
    }
}

#[test]
fn on_a_training_road_the_estimated_rates_and_deflections_follow_the_car() {
    let passive = run(LawName::Passive, 20.0, None);
    for law in [LawName::Passive, LawName::Lqr, LawName::AnfsmcEqFixed] {
        let r = if law == LawName::Passive {
            &passive
        } else {
            &run(law, 20.0, None)
        };
        for (i, name) in RATES {
            let share = r.error[i] / passive.truth[i];
            eprintln!(
                "{law:?} {name}: error {:.5}, passive {:.5} ({:.1} %)",
                r.error[i],
                passive.truth[i],
                100.0 * share
            );
            // The goal is 10 % of the passive car's RMS on the validation roads; here, on a
            // training road, 12 % bounds what the default configuration gives (7.4 % at
            // most, the passive car's heave rate).
            assert!(share <= 0.12, "{law:?} {name}: {:.1} %", 100.0 * share);
        }
        for (c, e) in r.deflection_error.iter().enumerate() {
            assert!(*e <= 0.001, "{law:?} deflection {c}: {e} m RMS");
        }
        // The displacements are not held to a bound (see the README): printed for the record.
        for (i, name) in DISPLACEMENTS {
            eprintln!(
                "{law:?} {name}: error {:.5}, passive {:.5} ({:.1} %)",
                r.error[i],
                passive.truth[i],
                100.0 * r.error[i] / passive.truth[i]
            );
        }
    }
}

#[test]
fn no_sensor_is_flagged_in_two_minutes_of_a_training_road() {
    let r = run(LawName::AnfsmcEqFixed, 120.0, None);
    assert!(r.flags.is_empty(), "{:?}", r.flags);
}

/// A fault `kind` on sensor `i` from t = 3 s: the first flag is that sensor's, within
/// `within` seconds.
fn first_flag_is_itself(i: usize, kind: &str, within: f64) {
    let name = sensor::NAMES[i];
    let r = run(
        LawName::AnfsmcEqFixed,
        3.0 + within + 0.1,
        Some(&format!("{name}:{kind}@3")),
    );
    let first = r.flags.first().copied();
    eprintln!("{name} {kind}: first flag {first:?}");
    assert!(
        first.is_some_and(|(t, s)| s == i && (3.0..=3.0 + within).contains(&t)),
        "{name} {kind}: first flag {first:?}"
    );
}

#[test]
fn a_ride_height_reading_half_as_much_again_is_flagged_as_itself() {
    // A 50 % gain error at each corner: under anfsmc-eq-fixed the fronts are flagged at
    // once, the rears after 58 and 24 ms (142 and 90 ms under the common threshold of 200;
    // 0.83-0.86 s while the accelerometers' noise left out the unmodelled force).
    for corner in 0..4 {
        first_flag_is_itself(sensor::RIDE + corner, "gain", 0.2);
    }
}

#[test]
fn every_sensor_stuck_is_flagged_as_itself_within_100_ms() {
    // Its reading frozen while the filter's prediction of it moves: 18 ms (nine repeats and
    // the run's motion) for every sensor but the seat deflection (32 ms) in one run.
    for i in 0..sensor::NAMES.len() {
        first_flag_is_itself(i, "stuck", 0.1);
    }
}

#[test]
fn a_ride_height_bias_of_ten_sigma_is_flagged_as_itself_within_100_ms() {
    // 2 ms at every corner (its first window sum over 100; never within 1 s at 200).
    for corner in 0..4 {
        first_flag_is_itself(sensor::RIDE + corner, "bias", 0.1);
    }
}

#[test]
fn ideal_sensors_are_never_called_stuck_at_rest_or_on_the_road() {
    // Without noise a reading repeats whenever the car moves less than its DBC resolution
    // in a cycle: at rest it always does, and that is no fault.
    let flat: RoadSpec = "sine:1:0".parse().unwrap();
    for (road, what) in [(flat, "at rest"), (RoadSpec::Iso8608('C'), "on the road")] {
        let r = run_with(
            LawName::AnfsmcEqFixed,
            road,
            1,
            20.0,
            None,
            SensorNoise::Off,
        );
        assert!(r.flags.is_empty(), "{what}: {:?}", r.flags);
    }
}

#[test]
#[ignore = "a measurement: prints how soon each sensor's faults are flagged (cargo test --release -p suspd --test observer_estimates -- --ignored --nocapture)"]
fn measurement_how_soon_each_sensor_fault_is_flagged() {
    let mut as_itself = 0;
    let mut total = 0;
    for (i, name) in sensor::NAMES.iter().enumerate() {
        for kind in ["stuck", "bias", "gain"] {
            let r = run(
                LawName::AnfsmcEqFixed,
                4.0,
                Some(&format!("{name}:{kind}@3")),
            );
            let first = r.flags.iter().find(|(t, _)| *t >= 3.0).copied();
            let early = r.flags.iter().filter(|(t, _)| *t < 3.0).count();
            let verdict = match first {
                Some((t, s)) if s == i && t - 3.0 <= 0.1 => {
                    as_itself += 1;
                    "ok"
                }
                Some((_, s)) if s == i => "late",
                Some(_) => "other",
                None => "none",
            };
            total += 1;
            eprintln!(
                "{name:>16} {kind:<5} {verdict:<5} own {:5.0} others {:5.0} {}{}",
                r.peak_sums_after_3_s[i],
                (0..13)
                    .filter(|&j| j != i)
                    .map(|j| r.peak_sums_after_3_s[j])
                    .fold(0.0, f64::max),
                first.map_or("-".into(), |(t, s)| format!(
                    "{:6.0} ms as {}",
                    1000.0 * (t - 3.0),
                    sensor::NAMES[s]
                )),
                if early > 0 {
                    format!("  ({early} flags before the fault)")
                } else {
                    String::new()
                }
            );
        }
    }
    eprintln!("{as_itself} of {total} flagged as themselves within 100 ms");
}

#[test]
#[ignore = "a measurement: false flags in ten minutes (cargo test --release -p suspd --test observer_estimates -- --ignored --nocapture)"]
fn measurement_false_flags_in_ten_minutes_of_iso8608_c() {
    for seed in [1, 101] {
        for law in [LawName::AnfsmcEqFixed, LawName::Lqr] {
            let r = run_on(law, seed, 600.0, None);
            let named: Vec<(f64, &str)> = r
                .flags
                .iter()
                .map(|(t, s)| (*t, sensor::NAMES[*s]))
                .collect();
            eprintln!("seed {seed} {law:?}: {} flags {named:?}", r.flags.len());
            eprintln!("  peak window sums {:.0?}", r.peak_sums);
        }
    }
}
