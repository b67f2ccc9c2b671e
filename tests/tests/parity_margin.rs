//! The kinematic parity test's margin on the training set: its largest projection on every
//! training case under the tuned laws, against its threshold ($PARITY_SAMPLING_ERROR sets
//! `parity_sampling_error`).

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use hil::lockstep::{run, Bench};
use hil::tune::sets::TuningSet;
use suspd::config::Measurements;
use suspd::laws::LawName;

#[test]
#[ignore = "a measurement: the parity test's largest projection per law on the training set (cargo test --release -p hil --test parity_margin -- --ignored --nocapture)"]
fn measurement_parity_projection_on_the_training_set() {
    let cases = TuningSet::Train.cases();
    let factor: f64 = std::env::var("PARITY_SAMPLING_ERROR")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1.0);
    for law in [
        LawName::Passive,
        LawName::SemiActive,
        LawName::Skyhook,
        LawName::Lqr,
        LawName::Anfsmc,
        LawName::AnfsmcEq,
    ] {
        let (mut largest, mut flags, mut on) = (0.0f64, 0, String::new());
        for case in &cases {
            let mut bench = Bench::new(
                case.road.parse().unwrap(),
                case.speed,
                case.seed,
                Some(case.duration),
            )
            .unwrap();
            bench.measurements = Measurements::Sensor;
            bench.observer.parity_sampling_error = factor;
            case.car.apply(&mut bench.car);
            let out = run(&bench.spec(law), |_| {}).unwrap();
            let observer = out.controller.observer().unwrap();
            flags += observer.flag_counts().iter().sum::<u64>();
            if observer.parity_peak() > largest {
                largest = observer.parity_peak();
                on = format!(
                    "{} at {} m/s seed {}, {}",
                    case.road,
                    case.speed,
                    case.seed,
                    case.car.label()
                );
            }
        }
        eprintln!(
            "{law:?}: largest projection {largest:.2} spreads ({on}); {flags} flags on {} cases",
            cases.len()
        );
    }
}
