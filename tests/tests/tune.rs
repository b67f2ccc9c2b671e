//! `hil tune` on the small test set: deterministic, shards that merge into the unsharded
//! result, a `--laws` file that carries the winner, sets that never meet.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use hil::tune::sets::{self, TuningSet};
use hil::tune::space::Space;
use hil::tune::{laws_toml, merge, tune, Shard, TuneRecord, TuneSpec};
use plant_emulator::road::RoadSpec;
use suspd::config::Measurements;
use suspd::laws::{LawConfig, LawName};

fn spec(law: LawName, measurements: Measurements) -> TuneSpec {
    TuneSpec {
        law,
        budget: 6,
        starts: 2,
        set: TuningSet::Test,
        seed: 7,
        measurements,
    }
}

#[test]
fn the_test_set_tunes_to_the_same_gains_twice() {
    let spec = spec(LawName::Skyhook, Measurements::Sensor);
    let a = tune(&spec, None, |_, _, _| {}).unwrap();
    let b = tune(&spec, None, |_, _, _| {}).unwrap();
    assert_eq!(a, b);
    assert_eq!(laws_toml(&a).unwrap(), laws_toml(&b).unwrap());
    assert_eq!(a.starts.iter().map(|s| s.evaluations).sum::<usize>(), 6);
    let best = a.best.as_ref().expect("a scored candidate");
    assert!(
        best.objective.is_finite() && best.objective > 0.0,
        "{best:?}"
    );
    // Another seed searches elsewhere.
    let other = tune(&TuneSpec { seed: 8, ..spec }, None, |_, _, _| {}).unwrap();
    assert_ne!(other.starts[1].unit, a.starts[1].unit);
}

#[test]
fn two_shards_merged_equal_the_unsharded_run() {
    let spec = spec(LawName::Anfsmc, Measurements::State);
    let whole = tune(&spec, None, |_, _, _| {}).unwrap();
    let shards: Vec<_> = [1, 2]
        .map(|index| tune(&spec, Some(Shard { index, count: 2 }), |_, _, _| {}).unwrap())
        .into_iter()
        .collect();
    assert_eq!(shards[0].starts.len(), 1);
    assert_eq!(shards[1].starts.len(), 1);
    // Either order.
    let merged = merge(&[shards[1].clone(), shards[0].clone()]).unwrap();
    assert_eq!(merged, whole);
    assert_eq!(laws_toml(&merged).unwrap(), laws_toml(&whole).unwrap());
    // A shard missing or given twice is refused.
    let e = merge(&shards[..1]).unwrap_err().to_string();
    assert!(e.contains("2/2 is missing"), "{e}");
    let e = merge(&[shards[0].clone(), shards[0].clone()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("came twice"), "{e}");
    assert!(merge(&[whole]).is_err(), "a whole tuning is not a shard");
}

#[test]
fn the_laws_file_carries_the_best_gains_and_nothing_else() {
    let spec = spec(LawName::Skyhook, Measurements::State);
    let record = tune(&spec, None, |_, _, _| {}).unwrap();
    let text = laws_toml(&record).unwrap();
    let loaded = LawConfig::from_toml_table(toml::from_str(&text).unwrap()).unwrap();
    let space = Space::of(LawName::Skyhook).unwrap();
    let best = record.best.unwrap();
    for ((name, got), (_, want)) in space.values(&loaded).iter().zip(&best.gains) {
        assert!(
            (got - want).abs() <= 1e-12 * want.abs(),
            "{name}: {got} vs {want}"
        );
    }
    let defaults = LawConfig::default();
    assert_eq!(loaded.lqr, defaults.lqr);
    assert_eq!(loaded.anfsmc, defaults.anfsmc);
    assert!(
        text.contains("[skyhook]") && !text.contains("[lqr]"),
        "{text}"
    );
    // The header says how to make it again.
    assert!(
        text.contains("--law skyhook --set test") && text.contains("(state measurements)"),
        "{text}"
    );
}

#[test]
fn bad_requests_are_refused_with_a_reason() {
    for bad in ["0/2", "3/2", "1", "a/b", "1/0"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
    assert_eq!("2/8".parse::<Shard>(), Ok(Shard { index: 2, count: 8 }));
    let e = tune(
        &spec(LawName::Passive, Measurements::State),
        None,
        |_, _, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("no gains to tune"), "{e}");
    let three = Some(Shard { index: 3, count: 3 });
    let e = tune(
        &spec(LawName::Skyhook, Measurements::State),
        three,
        |_, _, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("holds none"), "{e}");
}

#[test]
fn no_validation_case_is_a_training_road_and_every_training_case_is() {
    for case in sets::training() {
        let road: RoadSpec = case.road.parse().unwrap();
        assert!(
            sets::is_training_road(&road, case.speed, case.seed),
            "{case:?}"
        );
    }
    let validation = sets::validation();
    assert!(validation.len() >= 12, "{}", validation.len());
    for case in validation {
        let road: RoadSpec = case.road.parse().unwrap();
        assert!(
            !sets::is_training_road(&road, case.speed, case.seed),
            "{}",
            case.label()
        );
        case.bench().unwrap();
    }
    assert_eq!(sets::training().len(), 24);
}

#[test]
fn every_law_with_gains_has_a_space_whose_centre_builds() {
    for law in LawName::ALL {
        let Some(space) = Space::of(law) else {
            assert_eq!(law, LawName::Passive);
            continue;
        };
        let centre = space.config(&LawConfig::default(), &vec![0.5; space.dims.len()]);
        let back = space.unit_of(&centre);
        for (dim, u) in space.dims.iter().zip(back) {
            assert!((u - 0.5).abs() < 1e-9, "{}: {u}", dim.name);
        }
        suspd::laws::build(law, &centre, &suspd::Vehicle::default(), 0.002)
            .unwrap_or_else(|e| panic!("{law}: {e}"));
    }
}

/// Every shipped gains file is what `hil tune` wrote from its record beside it, and that
/// record is a tuning on the training set.
#[test]
fn every_shipped_gains_file_is_hil_tune_output_on_the_training_set() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../daemon/gains");
    let training: Vec<String> = sets::training().iter().map(sets::Case::label).collect();
    for (law, text) in suspd::laws::shipped::FILES {
        let json = std::fs::read_to_string(dir.join(format!("{law}.json"))).unwrap();
        let record: TuneRecord = serde_json::from_str(&json).unwrap();
        assert_eq!(record.spec.law.as_str(), law);
        assert_eq!(record.spec.set, TuningSet::Train, "{law}");
        assert_eq!(record.spec.measurements, Measurements::Sensor, "{law}");
        assert_eq!(record.shard, None, "{law}");
        assert_eq!(record.cases, training, "{law}");
        assert_eq!(laws_toml(&record).unwrap(), text, "{law}");
        let best = record.best.as_ref().unwrap();
        eprintln!(
            "{law}: objective {:.4}, budget {}, {} starts",
            best.objective, record.spec.budget, record.spec.starts
        );
        assert!(best.objective.is_finite(), "{law}");
    }
}

#[test]
fn drives_are_classed_training_validation_or_other() {
    use plant_emulator::CarParams;
    use sets::{classify, CarChange, RoadSet};
    let car = |change: CarChange| {
        let mut car = CarParams::default();
        change.apply(&mut car);
        car
    };
    let road = |s: &str| s.parse::<RoadSpec>().unwrap();
    let nominal = car(CarChange::Nominal);
    for (road_name, speed, seed, duration, car, set) in [
        ("paper-bumps", 20.0, 1, 24.0, &nominal, RoadSet::Validation),
        // A deterministic road does not depend on its seed.
        ("paper-bumps", 20.0, 9, 24.0, &nominal, RoadSet::Validation),
        (
            "paper-bumps",
            20.0,
            1,
            24.0,
            &car(CarChange::BodyMass(1.3)),
            RoadSet::Validation,
        ),
        (
            "paper-bumps",
            20.0,
            1,
            24.0,
            &car(CarChange::BodyMass(1.2)),
            RoadSet::Training,
        ),
        ("iso8608:C", 10.0, 1, 60.0, &nominal, RoadSet::Training),
        ("iso8608:C", 20.0, 101, 60.0, &nominal, RoadSet::Validation),
        ("iso8608:C", 20.0, 7, 60.0, &nominal, RoadSet::Other),
        ("paper-bumps", 25.0, 1, 24.0, &nominal, RoadSet::Other),
        (
            "paper-bumps",
            20.0,
            1,
            24.0,
            &car(CarChange::Springs(0.8)),
            RoadSet::Other,
        ),
    ] {
        assert_eq!(
            classify(&road(road_name), speed, seed, duration, car),
            set,
            "{road_name} {speed} m/s seed {seed}"
        );
    }
}
