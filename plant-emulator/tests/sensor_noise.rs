//! The sensors' errors: noise of the σ the params file gives, offsets within their bounds,
//! bias drift, determinism for a seed, and each fault kind doing what it says.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use plant_emulator::node::{Measurements, PlantNode};
use plant_emulator::road::{Drive, RoadSpec};
use plant_emulator::sensor_faults::{FaultPlan, Sensor, SensorFault};
use plant_emulator::sensor_noise::{SensorModel, SensorNoise, SensorParams};
use plant_emulator::sensors::Sensed;
use plant_emulator::sim::Simulation;
use plant_emulator::{Car, CarParams};

const DT: f64 = 0.002;

fn params() -> SensorParams {
    CarParams::default().sensors
}

fn model(faults: &[&str]) -> SensorModel {
    let faults = faults.iter().map(|f| f.parse().unwrap()).collect();
    SensorModel::new(&params(), SensorNoise::On, FaultPlan::new(faults))
}

/// Readings of a car at rest (true values zero) for `n` samples.
fn at_rest(model: &mut SensorModel, n: usize) -> Vec<Sensed> {
    (0..n)
        .map(|k| model.read(&Sensed::default(), k as f64 * DT))
        .collect()
}

fn mean_and_sigma(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

#[test]
fn every_sensor_has_the_noise_and_offset_bounds_of_the_params_file() {
    let p = params();
    let readings = at_rest(&mut model(&[]), 20_000);
    for sensor in Sensor::ALL {
        let values: Vec<f64> = readings.iter().map(|r| sensor.get(r)).collect();
        let (mean, sigma) = mean_and_sigma(&values);
        let want = p.sigma(sensor);
        // 20,000 samples: the sample σ lies within 2 % of σ (about 6 standard errors).
        assert!(
            (sigma / want - 1.0).abs() < 0.02,
            "{}: σ {sigma} against {want}",
            sensor.name()
        );
        let bound = match sensor {
            Sensor::RideHeight(_) | Sensor::SeatDeflection => p.ride_height_offset,
            Sensor::HubAccel(_) => p.hub_accel_offset,
            Sensor::PitchRate | Sensor::RollRate => {
                // the initial bias plus at most 6 σ of its walk over the 40 s
                p.gyro_initial_bias + 6.0 * p.gyro_bias_walk * 40f64.sqrt()
            }
            Sensor::BodyAccel => 6.0 * p.body_accel_bias_walk * 40f64.sqrt(),
            Sensor::SeatAccel => 0.0,
        };
        let standard_error = 4.0 * want / (values.len() as f64).sqrt();
        assert!(
            mean.abs() <= bound + standard_error,
            "{}: mean {mean} beyond the offset bound {bound}",
            sensor.name()
        );
    }
    // The offsets differ between sensors: they are drawn, not one constant.
    let fl: Vec<f64> = readings.iter().map(|r| r.deflection[0]).collect();
    let fr: Vec<f64> = readings.iter().map(|r| r.deflection[1]).collect();
    assert_ne!(mean_and_sigma(&fl).0, mean_and_sigma(&fr).0);
}

#[test]
fn the_body_accelerometer_bias_walks_at_the_rate_of_the_params_file() {
    // Over 400 independent sensors (seeds), the bias after 100 s has σ = walk · √100.
    let mut p = params();
    p.body_accel_noise = 0.0;
    let mut finals = Vec::new();
    for seed in 0..400 {
        p.seed = seed;
        let mut m = SensorModel::new(&p, SensorNoise::On, FaultPlan::default());
        let mut last = 0.0;
        for k in 0..=1000 {
            last = m.read(&Sensed::default(), k as f64 * 0.1).body_accel;
        }
        finals.push(last);
    }
    let (_, sigma) = mean_and_sigma(&finals);
    let want = p.body_accel_bias_walk * 10.0;
    // 400 samples: σ within 15 % (about 4 standard errors).
    assert!(
        (sigma / want - 1.0).abs() < 0.15,
        "σ {sigma} against {want}"
    );
}

#[test]
fn a_seed_gives_one_sequence_and_a_repeated_sample_time_the_same_reading() {
    let a = at_rest(&mut model(&[]), 100);
    let b = at_rest(&mut model(&[]), 100);
    assert_eq!(a, b);
    let mut m = model(&[]);
    let first = m.read(&Sensed::default(), 0.5);
    assert_eq!(m.read(&Sensed::default(), 0.5), first);
    let mut other = params();
    other.seed += 1;
    let c = at_rest(
        &mut SensorModel::new(&other, SensorNoise::On, FaultPlan::default()),
        100,
    );
    assert_ne!(a, c);
}

#[test]
fn noise_off_reads_the_true_values() {
    let truth = Sensed {
        deflection: [0.01, -0.02, 0.003, 0.0],
        hub_accel: [1.0, 2.0, -3.0, 4.0],
        body_accel: 0.5,
        pitch_rate: 0.1,
        roll_rate: -0.2,
        seat_accel: 0.7,
        seat_deflection: -0.004,
    };
    let mut m = SensorModel::new(&params(), SensorNoise::Off, FaultPlan::default());
    assert_eq!(m.read(&truth, 0.0), truth);
    assert_eq!(m.read(&truth, 1.0), truth);
}

/// A sine on every sensor, so a stuck one is visibly stuck.
fn moving(t: f64) -> Sensed {
    let v = (2.0 * std::f64::consts::PI * t).sin();
    Sensed {
        deflection: [0.01 * v; 4],
        hub_accel: [5.0 * v; 4],
        body_accel: v,
        pitch_rate: 0.1 * v,
        roll_rate: 0.1 * v,
        seat_accel: v,
        seat_deflection: 0.01 * v,
    }
}

#[test]
fn each_fault_kind_changes_its_sensor_only_from_its_start_for_its_duration() {
    let p = params();
    for sensor in Sensor::ALL {
        let name = sensor.name();
        let run = |fault: Option<String>| -> Vec<Sensed> {
            let faults = fault.iter().map(|f| f.parse().unwrap()).collect();
            let mut m = SensorModel::new(&p, SensorNoise::Off, FaultPlan::new(faults));
            (0..1000)
                .map(|k| m.read(&moving(k as f64 * DT), k as f64 * DT))
                .collect()
        };
        let clean = run(None);
        // Active on [0.5 s, 1.0 s): samples 250..500.
        for kind in ["stuck", "bias", "gain"] {
            let faulty = run(Some(format!("{name}:{kind}@0.5+0.5")));
            for k in 0..1000 {
                for other in Sensor::ALL.into_iter().filter(|s| *s != sensor) {
                    assert_eq!(other.get(&faulty[k]), other.get(&clean[k]));
                }
                let (got, truth) = (sensor.get(&faulty[k]), sensor.get(&clean[k]));
                if !(250..500).contains(&k) {
                    assert_eq!(got, truth, "{name}:{kind} at sample {k}");
                    continue;
                }
                let want = match kind {
                    "stuck" => sensor.get(&clean[249]),
                    "bias" => truth + 10.0 * p.sigma(sensor),
                    _ => truth * 1.5,
                };
                assert!(
                    (got - want).abs() < 1e-12,
                    "{name}:{kind}: {got} not {want}"
                );
            }
        }
    }
}

fn moving_node(fault: &str) -> PlantNode {
    let params = CarParams::default();
    let g = &params.geometry;
    let road = RoadSpec::PaperBumps
        .build(
            Drive {
                speed: 20.0,
                duration: 2.0,
                seed: 1,
            },
            g.cg_to_front_axle + g.cg_to_rear_axle,
        )
        .unwrap();
    let sim = Simulation::new(Car::new(params.clone()), road);
    let plan = FaultPlan::new(vec![fault.parse().unwrap()]);
    PlantNode::new(sim, 2, false, Default::default())
        .with_sensor_model(SensorModel::new(&params.sensors, SensorNoise::On, plan))
        .with_measurements(Measurements::Sensor)
}

#[test]
fn a_missing_fault_withholds_the_frame_of_its_sensor_for_its_duration() {
    for (sensor, id) in [
        ("ride_rl", 0x210),
        ("hub_fr", 0x211),
        ("roll_rate", 0x212),
        ("seat_accel", 0x212),
        ("seat_deflection", 0x213),
    ] {
        // [0.099 s, 0.119 s): the sets of cycles 50..60 (0.100..0.118 s), none on a boundary.
        let mut node = moving_node(&format!("{sensor}:missing@0.099+0.02"));
        for cycle in 0..100 {
            let ids: Vec<u32> = node.measurement_frames().map(|f| f.id().raw()).collect();
            let expected: Vec<u32> = [0x210, 0x211, 0x212, 0x213]
                .into_iter()
                .filter(|i| !((50..60).contains(&cycle) && *i == id))
                .collect();
            assert_eq!(ids, expected, "{sensor} in cycle {cycle}");
            node.advance();
        }
    }
}

#[test]
fn a_malformed_fault_is_one_line_naming_what_is_wrong() {
    for (text, says) in [
        ("hub_fl", "the form is SENSOR:KIND@START"),
        ("hub_xx:stuck@1", "no sensor \"hub_xx\""),
        ("hub_fl:melted@1", "no fault kind \"melted\""),
        ("hub_fl:stuck@soon", "start \"soon\" is not a time"),
        ("hub_fl:stuck@1+-2", "duration \"-2\" is not a time"),
        ("hub_fl:stuck@NaN", "start \"NaN\" is not a time"),
    ] {
        let e = text.parse::<SensorFault>().unwrap_err();
        assert!(e.contains(says), "{text}: {e}");
        assert!(!e.contains('\n'));
    }
    let f: SensorFault = "seat_deflection:gain@2.5+1".parse().unwrap();
    assert_eq!(f.to_string(), "seat_deflection:gain@2.5+1");
}
