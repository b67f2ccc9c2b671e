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
    /// Which test raised each: χ², stuck or parity.
    flag_tests: Vec<&'static str>,
    /// Each sensor's largest χ² window sum.
    peak_sums: [f64; 13],
    /// The observer's largest parity projection, in spreads, from t = 2 s.
    parity_projection_peak: f64,
    /// Kinematic parity residuals less their slow mean, from t = 2 s: RMS and peak.
    parity_rms: [f64; 5],
    parity_peak: [f64; 5],
    /// The same every 10 ms from t = 3 s for 200 ms.
    parity_after_3_s: Vec<[f64; 5]>,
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

/// `run` with `observer_toml` (an `[observer]` table's keys) over the defaults.
fn run_configured(observer_toml: &str, fault: &str, seconds: f64) -> Run {
    run_with_config(
        LawName::AnfsmcEqFixed,
        RoadSpec::Iso8608('C'),
        1,
        seconds,
        Some(fault),
        SensorNoise::On,
        Some(observer_toml),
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
    run_with_config(law, road, seed, seconds, fault, noise, None)
}

fn run_with_config(
    law: LawName,
    road: RoadSpec,
    seed: u64,
    seconds: f64,
    fault: Option<&str>,
    noise: SensorNoise,
    observer_toml: Option<&str>,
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
    // table's keys), to compare them; `run_configured` from its argument.
    let base: ObserverConfig = observer_toml
        .map(str::to_string)
        .or_else(|| std::env::var("OBSERVER_TOML").ok())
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
    let mut flag_tests = Vec::new();
    let mut peak_sums = [0.0f64; 13];
    let mut n = 0.0;
    let mut parity = suspd::observer::parity::KinematicParity::new(
        &vehicle,
        config.parity_stretch_cycles,
        config.parity_smoothing_cycles,
        config.chi2_pause_travel * vehicle.rattle_space,
        DT,
    );
    let (mut parity_mean, mut parity_sq, mut parity_peak) = ([0.0; 5], [0.0; 5], [0.0f64; 5]);
    let mut parity_after_3_s = Vec::new();
    let mut parity_projection_peak = 0.0f64;
    for k in 0..(seconds / DT).round() as usize {
        let ideal = sense(&sim);
        let y = reading(&sensors.read(&ideal, sim.time()));
        if let Some(r) = parity.observe(&y) {
            let mut d = [0.0; 5];
            for j in 0..5 {
                d[j] = r[j] - parity_mean[j];
                parity_mean[j] += d[j] * DT / config.parity_mean_time;
            }
            if k as f64 * DT >= 2.0 {
                for j in 0..5 {
                    parity_sq[j] += d[j] * d[j];
                    parity_peak[j] = parity_peak[j].max(d[j].abs());
                }
            }
            if (3.0..3.2).contains(&sim.time()) && k % 5 == 0 {
                parity_after_3_s.push(d);
            }
        }
        let estimate = observer.step(Some(&y));
        if k as f64 * DT >= 2.0 {
            let largest = observer
                .parity_projections()
                .map_or(0.0, |p| p.iter().fold(0.0f64, |m, v| m.max(*v)));
            parity_projection_peak = parity_projection_peak.max(largest.sqrt());
        }
        if let Change::Flagged(i) | Change::Frozen(i) | Change::Inconsistent(i) = estimate.change {
            flags.push((sim.time(), i));
            flag_tests.push(match estimate.change {
                Change::Frozen(_) => "stuck",
                Change::Inconsistent(_) => "parity",
                _ => "χ²",
            });
        }
        for (peak, sum) in peak_sums.iter_mut().zip(observer.chi2_sums()) {
            *peak = peak.max(*sum);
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
        flag_tests,
        peak_sums,
        parity_projection_peak,
        parity_rms: parity_sq.map(|v| (v / n).sqrt()),
        parity_peak,
        parity_after_3_s,
    }
}

#[test]
#[ignore = "a measurement: the kinematic parity residuals (FL, FR, RL, RR, seat) in a healthy minute and every 20 ms from a fault, in the healthy spreads (cargo test --release -p suspd --test observer_estimates -- --ignored --nocapture measurement_kinematic)"]
fn measurement_kinematic_parity_residuals() {
    let healthy = run(LawName::AnfsmcEqFixed, 60.0, None);
    eprintln!(
        "healthy rms {:.2?} mm, peak {:.2?} mm",
        healthy.parity_rms.map(|v| v * 1e3),
        healthy.parity_peak.map(|v| v * 1e3)
    );
    for name in sensor::NAMES {
        for kind in ["bias", "gain"] {
            let r = run(
                LawName::AnfsmcEqFixed,
                3.3,
                Some(&format!("{name}:{kind}@3")),
            );
            let z: Vec<String> = r
                .parity_after_3_s
                .iter()
                .step_by(2)
                .map(|d| {
                    format!(
                        "{:?}",
                        d.iter()
                            .zip(healthy.parity_rms)
                            .map(|(v, s)| (v / s).round() as i64)
                            .collect::<Vec<_>>()
                    )
                })
                .collect();
            eprintln!("{name:>16} {kind:<5} {}", z.join(" "));
        }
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

/// When the faults below start, s.
const FAULT_ONSET_S: f64 = 3.0;

/// Whole cycles from the faults' onset to `t`, a sample's time: the plant's clock sums its
/// steps, so a time on the cycle grid can sit a hair off it (3.1 s read as 3.1 + 4e-16).
fn cycles_after_onset(t: f64) -> i64 {
    ((t - FAULT_ONSET_S) / DT).round() as i64
}

/// Whole cycles in `seconds`.
fn cycles(seconds: f64) -> i64 {
    (seconds / DT).round() as i64
}

/// A fault `kind` on sensor `i` from t = 3 s: the first flag is that sensor's, within
/// `within` seconds.
fn first_flag_is_itself(i: usize, kind: &str, within: f64) {
    first_flag_is_itself_with("", i, kind, within);
}

/// [`first_flag_is_itself`] with `observer_toml` over the default configuration.
fn first_flag_is_itself_with(observer_toml: &str, i: usize, kind: &str, within: f64) {
    let name = sensor::NAMES[i];
    let r = run_configured(
        observer_toml,
        &format!("{name}:{kind}@{FAULT_ONSET_S}"),
        FAULT_ONSET_S + within + 0.1,
    );
    let first = r.flags.first().copied();
    eprintln!(
        "{name} {kind}: first flag {first:?} by {:?}",
        r.flag_tests.first()
    );
    assert!(
        first.is_some_and(|(t, s)| s == i && (0..=cycles(within)).contains(&cycles_after_onset(t))),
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
fn accelerometer_and_gyro_biases_break_the_kinematic_relations_as_themselves_within_100_ms() {
    // The kinematic parity test (README "From the car's sensors") names them on the
    // training seed 1 after 44 ms (pitch gyro), 54 ms (roll gyro), 64-76 ms (hubs) and
    // 94 ms (body accelerometer). The gain errors show only as their sensor's signal
    // moves, and not on every seed in time.
    first_flag_is_itself(sensor::PITCH_RATE, "bias", 0.1);
    first_flag_is_itself(sensor::ROLL_RATE, "bias", 0.1);
    for corner in 0..4 {
        first_flag_is_itself(sensor::HUB + corner, "bias", 0.1);
    }
    first_flag_is_itself(sensor::BODY_ACCEL, "bias", 0.1);
}

#[test]
fn a_seat_accelerometer_bias_of_ten_sigma_is_flagged_as_itself_within_100_ms() {
    // 18 ms by its χ² test, on its innovations' learnt spread (0.025-0.033 m/s² RMS on
    // every road; the model's σ, 5.6 m/s², is the seat's allowance for unmodelled force).
    first_flag_is_itself(sensor::SEAT_ACCEL, "bias", 0.1);
}

#[test]
fn on_the_model_s_sigma_a_seat_accelerometer_bias_waits_for_the_parity_test() {
    // What the learnt spread adds: on the model's σ the χ² test cannot see the bias, and
    // the kinematic parity test names it after 152 ms.
    let r = run_configured(
        "seat_accel_spread_time = 0",
        &format!("seat_accel:bias@{FAULT_ONSET_S}"),
        FAULT_ONSET_S + 0.3,
    );
    let first = r.flags.first().copied();
    assert!(
        first.is_some_and(|(t, s)| s == sensor::SEAT_ACCEL && cycles_after_onset(t) > cycles(0.1)),
        "first flag {first:?} by {:?}",
        r.flag_tests.first()
    );
}

#[test]
fn a_front_hub_reading_half_as_much_again_breaks_the_kinematic_relations_as_itself_in_100_ms() {
    // 36 and 44 ms here. A rear hub's is named as its ride height on some roads, by the χ²
    // test first: on this one the rear right's, after 16 ms.
    for corner in 0..2 {
        first_flag_is_itself(sensor::HUB + corner, "gain", 0.1);
    }
}

#[test]
fn without_the_parity_test_a_hub_bias_goes_unflagged_for_a_second() {
    // What the test adds: the filter alone takes a hub's bias up into its slow states.
    let r = run_configured("parity_persistence = 0", "hub_fl:bias@3", 4.0);
    assert!(
        r.flags.iter().all(|(t, _)| cycles_after_onset(*t) < 0),
        "{:?}",
        r.flags
    );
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
#[ignore = "a measurement: prints how soon each sensor's faults are flagged, on the training seeds 1-3 or $FAULT_SEEDS (cargo test --release -p suspd --test observer_estimates -- --ignored --nocapture measurement_how)"]
fn measurement_how_soon_each_sensor_fault_is_flagged() {
    // The training seeds 1-3 unless $FAULT_SEEDS names others (`101,102,103`).
    let seeds: Vec<u64> = std::env::var("FAULT_SEEDS").map_or(vec![1, 2, 3], |list| {
        list.split(',')
            .map(|s| {
                s.trim()
                    .parse()
                    .expect("FAULT_SEEDS: seeds separated by commas")
            })
            .collect()
    });
    let (mut on_every_seed, mut runs_ok, mut faults) = (0, 0, 0);
    for (i, name) in sensor::NAMES.iter().enumerate() {
        for kind in ["stuck", "bias", "gain"] {
            let mut verdicts = Vec::new();
            for &seed in &seeds {
                let r = run_on(
                    LawName::AnfsmcEqFixed,
                    seed,
                    4.0,
                    Some(&format!("{name}:{kind}@{FAULT_ONSET_S}")),
                );
                let first_at = r
                    .flags
                    .iter()
                    .position(|(t, _)| cycles_after_onset(*t) >= 0);
                let early = r
                    .flags
                    .iter()
                    .filter(|(t, _)| cycles_after_onset(*t) < 0)
                    .count();
                let verdict = match first_at.map(|k| (r.flags[k], r.flag_tests[k])) {
                    Some(((t, s), by)) => format!(
                        "{}{:4.0} ms{} ({by})",
                        if s == i && cycles_after_onset(t) <= cycles(0.1) {
                            "ok "
                        } else {
                            "-- "
                        },
                        1000.0 * DT * cycles_after_onset(t) as f64,
                        if s == i {
                            String::new()
                        } else {
                            format!(" as {}", sensor::NAMES[s])
                        }
                    ),
                    None => "-- none within 1 s".into(),
                };
                let ok = verdict.starts_with("ok");
                runs_ok += usize::from(ok && early == 0);
                verdicts.push((ok && early == 0, verdict));
            }
            faults += 1;
            on_every_seed += usize::from(verdicts.iter().all(|(ok, _)| *ok));
            let shown: Vec<&str> = verdicts.iter().map(|(_, v)| v.as_str()).collect();
            eprintln!("{name:>16} {kind:<5} {}", shown.join(" | "));
        }
    }
    eprintln!(
        "{on_every_seed} of {faults} flagged as themselves within 100 ms on seeds {seeds:?}; {runs_ok} of {} runs",
        faults * seeds.len()
    );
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
            eprintln!(
                "  peak parity projection {:.1} spreads",
                r.parity_projection_peak
            );
        }
    }
}
