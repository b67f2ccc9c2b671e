//! The roads and cars gains are tuned on, and the ones they are judged on. The two never
//! meet: no validation road, speed, seed or car is in a training set.

use plant_emulator::road::RoadSpec;
use plant_emulator::CarParams;
use serde::{Deserialize, Serialize};

use crate::lockstep::Bench;

/// A change to the plant's car the controller is not told about.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CarChange {
    /// The car the controller's model describes.
    Nominal,
    /// Body mass times this.
    BodyMass(f64),
    /// Every corner spring rate times this.
    Springs(f64),
    /// Every corner damper rate times this.
    Dampers(f64),
}

impl CarChange {
    /// The changed car.
    pub fn apply(self, car: &mut CarParams) {
        match self {
            CarChange::Nominal => {}
            CarChange::BodyMass(f) => car.body.mass *= f,
            CarChange::Springs(f) => {
                car.suspension.front_stiffness *= f;
                car.suspension.rear_stiffness *= f;
            }
            CarChange::Dampers(f) => car.suspension.damping *= f,
        }
    }

    /// "nominal", "body mass +20 %".
    pub fn label(self) -> String {
        let pct = |f: f64| format!("{:+.0} %", 100.0 * (f - 1.0));
        match self {
            CarChange::Nominal => "nominal".into(),
            CarChange::BodyMass(f) => format!("body mass {}", pct(f)),
            CarChange::Springs(f) => format!("springs {}", pct(f)),
            CarChange::Dampers(f) => format!("dampers {}", pct(f)),
        }
    }
}

/// One road driven with one car.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// The road, as `--road` spells it.
    pub road: String,
    /// m/s.
    pub speed: f64,
    /// Random-road seed.
    pub seed: u64,
    /// s.
    pub duration: f64,
    /// The plant's car.
    pub car: CarChange,
}

impl Case {
    /// The bench of this case: default controller model and gains, the changed car.
    pub fn bench(&self) -> Result<Bench, plant_emulator::road::RoadError> {
        let road: RoadSpec = self.road.parse()?;
        let mut bench = Bench::new(road, self.speed, self.seed, Some(self.duration))?;
        self.car.apply(&mut bench.car);
        Ok(bench)
    }

    /// "iso8608:C 30 m/s seed 2, body mass +20 %".
    pub fn label(&self) -> String {
        format!(
            "{} {} m/s seed {}, {} s, {}",
            self.road,
            self.speed,
            self.seed,
            self.duration,
            self.car.label()
        )
    }
}

/// Which cases a tuning runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum TuningSet {
    /// ISO 8608 classes B, C, D at 10 and 30 m/s, seeds 1-2, 20 s each; the nominal car and
    /// body mass +20 %: 24 runs a candidate.
    Train,
    /// Two runs of the same shape (class C at 10 m/s, seed 1, 2 s, both cars), for tests.
    Test,
}

impl TuningSet {
    /// Its name on the command line and in a record.
    pub fn as_str(self) -> &'static str {
        match self {
            TuningSet::Train => "train",
            TuningSet::Test => "test",
        }
    }

    /// Its cases.
    pub fn cases(self) -> Vec<Case> {
        match self {
            TuningSet::Train => training(),
            TuningSet::Test => [CarChange::Nominal, CarChange::BodyMass(1.2)]
                .into_iter()
                .map(|car| Case {
                    road: "iso8608:C".into(),
                    speed: 10.0,
                    seed: 1,
                    duration: 2.0,
                    car,
                })
                .collect(),
        }
    }
}

const TRAINING_CLASSES: [&str; 3] = ["iso8608:B", "iso8608:C", "iso8608:D"];
const TRAINING_SPEEDS: [f64; 2] = [10.0, 30.0];
const TRAINING_SEEDS: [u64; 2] = [1, 2];
const TRAINING_CARS: [CarChange; 2] = [CarChange::Nominal, CarChange::BodyMass(1.2)];

/// The training set.
pub fn training() -> Vec<Case> {
    let mut cases = Vec::new();
    for road in TRAINING_CLASSES {
        for speed in TRAINING_SPEEDS {
            for seed in TRAINING_SEEDS {
                for car in TRAINING_CARS {
                    cases.push(Case {
                        road: road.into(),
                        speed,
                        seed,
                        duration: 20.0,
                        car,
                    });
                }
            }
        }
    }
    cases
}

/// The validation set: what README figures and robustness tables report.
pub fn validation() -> Vec<Case> {
    let case = |road: &str, speed: f64, seed: u64, duration: f64, car: CarChange| Case {
        road: road.into(),
        speed,
        seed,
        duration,
        car,
    };
    let mut cases = vec![case("paper-bumps", 20.0, 1, 24.0, CarChange::Nominal)];
    for (road, speed) in [("iso8608:C", 20.0), ("iso8608:D", 30.0)] {
        for seed in 101..=104 {
            cases.push(case(road, speed, seed, 60.0, CarChange::Nominal));
        }
    }
    cases.push(case("step:0.05:1", 20.0, 1, 5.0, CarChange::Nominal));
    cases.push(case("sweep:0.5:20:0.01", 20.0, 1, 20.0, CarChange::Nominal));
    for car in VALIDATION_CARS {
        cases.push(case("paper-bumps", 20.0, 1, 24.0, car));
    }
    cases
}

/// Whether a road driven at this speed and seed is one the training set drives: a random
/// road of a training class at a training speed and seed. Figures measured on it are
/// training figures, whatever the car.
pub fn is_training_road(road: &RoadSpec, speed: f64, seed: u64) -> bool {
    let name = road.to_string();
    TRAINING_CLASSES.contains(&name.as_str())
        && TRAINING_SPEEDS.contains(&speed)
        && TRAINING_SEEDS.contains(&seed)
}

/// The validation set's changed cars: the cars robustness tables report.
pub const VALIDATION_CARS: [CarChange; 3] = [
    CarChange::BodyMass(1.3),
    CarChange::Springs(0.7),
    CarChange::Dampers(1.3),
];

/// Where a drive stands against the shipped gains' tuning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoadSet {
    /// The road (or the car) is one gains were tuned on: its figures are training figures.
    Training,
    /// A case of the validation set.
    Validation,
    /// Neither tuned on nor in the validation set.
    Other,
}

impl RoadSet {
    /// "training", "validation", "other".
    pub fn as_str(self) -> &'static str {
        match self {
            RoadSet::Training => "training",
            RoadSet::Validation => "validation",
            RoadSet::Other => "other",
        }
    }
}

/// The change of `car` from the default car, when it is one of `changes`.
fn which_change(car: &CarParams, changes: &[CarChange]) -> Option<CarChange> {
    changes.iter().copied().find(|change| {
        let mut changed = CarParams::default();
        change.apply(&mut changed);
        changed == *car
    })
}

/// Classifies a drive: training when its road or its car is one the training set drives,
/// validation when it is a validation case, other when neither.
pub fn classify(road: &RoadSpec, speed: f64, seed: u64, duration: f64, car: &CarParams) -> RoadSet {
    let training_car = which_change(car, &TRAINING_CARS[1..]).is_some();
    if is_training_road(road, speed, seed) || training_car {
        return RoadSet::Training;
    }
    let change = which_change(car, &[CarChange::Nominal]).or(which_change(car, &VALIDATION_CARS));
    // Only a random road's profile depends on its seed.
    let seeded = matches!(road, RoadSpec::Iso8608(_));
    let validation = change.is_some_and(|change| {
        validation().iter().any(|case| {
            case.road.parse::<RoadSpec>().as_ref() == Ok(road)
                && case.speed == speed
                && (!seeded || case.seed == seed)
                && case.duration == duration
                && case.car == change
        })
    });
    if validation {
        RoadSet::Validation
    } else {
        RoadSet::Other
    }
}
