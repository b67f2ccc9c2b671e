//! One control step of each law (saturation and rate limit included), at the default
//! 500 Hz on the default vehicle. The default ANFSMC (four channels, nine rules each,
//! adaptation on) is the figure to watch; LQR is the anchor measured in the same run. The
//! observer's cycle (33 states, 13 sensors) is measured beside them.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use suspd::laws::{build, LawConfig, LawName};
use suspd::{Measurement, Vehicle};

fn measurement(k: u64) -> Measurement {
    let s = (k as f64 * 0.01).sin();
    Measurement {
        heave: 0.01 * s,
        pitch: -0.004 * s,
        roll: 0.006 * s,
        seat: 0.012 * s,
        wheel: [0.02 * s, -0.01 * s, 0.015 * s, 0.0],
        heave_rate: 0.1 * s,
        pitch_rate: 0.05,
        roll_rate: -0.08 * s,
        seat_rate: 0.12,
        wheel_rate: [0.4 * s, -0.2, 0.3, -0.1 * s],
    }
}

fn benches(c: &mut Criterion) {
    let vehicle = Vehicle::default();
    let config = LawConfig::default();
    let dt = 0.002;
    let inputs: Vec<Measurement> = (0..1024).map(measurement).collect();
    let mut group = c.benchmark_group("control_step");
    for law in LawName::ALL {
        let mut controller = build(law, &config, &vehicle, dt).expect("default gains design");
        let mut k = 0usize;
        group.bench_function(law.as_str(), |b| {
            b.iter(|| {
                k = (k + 1) & 1023;
                black_box(controller.step(black_box(&inputs[k]), dt))
            })
        });
    }
    group.finish();
    // The observer's cycle (predict, χ² tests, update) beside the law step, as suspd runs it
    // on the SENSOR group.
    let mut observer =
        suspd::observer::Observer::new(&suspd::observer::ObserverConfig::default(), &vehicle, dt)
            .expect("default observer design");
    let readings: Vec<suspd::observer::SensorReading> = (0..1024)
        .map(|k| std::array::from_fn(|i| 0.001 * ((k + i) as f64 * 0.02).sin()))
        .collect();
    let mut k = 0usize;
    c.bench_function("observer_step", |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            black_box(observer.step(Some(black_box(&readings[k]))))
        })
    });
    // The same without the kinematic parity test, for what it costs.
    let without = suspd::observer::ObserverConfig {
        parity_persistence: 0,
        ..Default::default()
    };
    let mut observer =
        suspd::observer::Observer::new(&without, &vehicle, dt).expect("default observer design");
    c.bench_function("observer_step_without_parity", |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            black_box(observer.step(Some(black_box(&readings[k]))))
        })
    });
}

criterion_group!(control, benches);
criterion_main!(control);
