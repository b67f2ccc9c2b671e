//! `report.json`'s `estimation`: suspd's `--estimate-log` against the emulator's
//! `states.csv`, per state. The observer's positions are relative to the road's slow mean,
//! so the truth is high-passed (first order) at the observer's road break before it is
//! compared, and each error stands beside the passive car's RMS of the same high-passed
//! state on the same road. Deflections need no filter: they are scored against the truth.

use std::collections::BTreeMap;
use std::path::Path;

use plant_emulator::actuator::ActuatorCommand;
use plant_emulator::road::{Drive, RoadSpec};
use plant_emulator::sim::Simulation;
use plant_emulator::states_csv::{self, StateRow};
use plant_emulator::{Car, CarParams};
use serde::{Deserialize, Serialize};
use suspd::estimate_log::STATE_COLUMNS;
use suspd::observer::ObserverConfig;
use suspd::Vehicle;

/// Scored from this time on: the filter starts from a car at rest on a flat road.
pub const SCORED_FROM_S: f64 = 2.0;

/// The estimate of one state over a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StateEstimate {
    /// Column name (`heave_rate`, `pitch`, ...).
    pub state: String,
    /// RMS of the estimate minus the high-passed truth.
    pub rms_error: f64,
    /// RMS of the passive car's high-passed state on the same road.
    pub passive_rms: f64,
    /// The one over the other, percent.
    pub percent_of_passive: f64,
}

/// The observer's estimates over a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Estimation {
    /// Rows in the estimate log.
    pub rows: u64,
    /// Rows suspd could not write (its writer fell behind): none for a whole log.
    pub dropped: u64,
    /// Cycles scored: a row of each file at the same step, from [`SCORED_FROM_S`].
    pub scored_cycles: u64,
    /// The high-pass break, cycles/m (`observer.road_break`), at the run's speed.
    pub road_break_cycles_per_m: f64,
    /// Per state.
    pub states: Vec<StateEstimate>,
    /// RMS of estimated minus true suspension deflection per corner (FL, FR, RL, RR), m.
    pub deflection_rms_error_m: [f64; 4],
}

/// Why the estimation could not be made.
#[derive(Debug, thiserror::Error)]
pub enum EstimationError {
    /// A file would not read.
    #[error("{0}: {1}")]
    Read(String, String),
    /// The two files share no scored step.
    #[error("the estimate log and states.csv share no step after {SCORED_FROM_S} s")]
    NoOverlap,
    /// The road of the run cannot be rebuilt for the passive car.
    #[error(transparent)]
    Road(#[from] plant_emulator::road::RoadError),
}

/// What the run was.
#[derive(Debug, Clone, Copy)]
pub struct RunOf<'a> {
    /// The road's spec, as `hil run --road` took it.
    pub road: &'a str,
    /// m/s.
    pub speed: f64,
    /// Road seed.
    pub seed: u64,
    /// The drive's length, s.
    pub duration: f64,
    /// Control period, s.
    pub dt: f64,
}

/// First-order high-pass at `break_hz`, one sample each `dt`.
struct HighPass {
    alpha: f64,
    last_input: [f64; 16],
    output: [f64; 16],
}

impl HighPass {
    fn new(break_hz: f64, dt: f64) -> Self {
        HighPass {
            alpha: 1.0 / (1.0 + 2.0 * std::f64::consts::PI * break_hz * dt),
            last_input: [0.0; 16],
            output: [0.0; 16],
        }
    }

    fn next(&mut self, x: &[f64; 16]) -> [f64; 16] {
        for ((out, input), last) in self.output.iter_mut().zip(x).zip(&self.last_input) {
            *out = self.alpha * (*out + input - last);
        }
        self.last_input = *x;
        self.output
    }
}

/// The estimation of a run from its two files; `dropped` from suspd's summary.
pub fn estimate(
    estimates: &Path,
    states: &Path,
    run: RunOf<'_>,
    dropped: u64,
) -> Result<Estimation, EstimationError> {
    let read = |path: &Path, e: &dyn std::fmt::Display| {
        EstimationError::Read(path.display().to_string(), e.to_string())
    };
    let mut by_step: BTreeMap<u32, [f64; 16]> = BTreeMap::new();
    let mut rows = 0;
    let mut reader = csv::Reader::from_path(estimates).map_err(|e| read(estimates, &e))?;
    let headers = reader.headers().map_err(|e| read(estimates, &e))?.clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| read(estimates, &format!("no column {name}")))
    };
    let step_column = column("step")?;
    let state_columns: Vec<usize> = STATE_COLUMNS
        .iter()
        .map(|name| column(name))
        .collect::<Result<_, _>>()?;
    for record in reader.records() {
        let record = record.map_err(|e| read(estimates, &e))?;
        let field = |i: usize| record.get(i).unwrap_or_default();
        let bad = |i: usize| read(estimates, &format!("row {}: {:?}", rows + 1, field(i)));
        let step: u32 = field(step_column).parse().map_err(|_| bad(step_column))?;
        let mut x = [0.0; 16];
        for (value, &i) in x.iter_mut().zip(&state_columns) {
            *value = field(i).parse().map_err(|_| bad(i))?;
        }
        // A step seen again (the car held at rest before the road) keeps its latest.
        by_step.insert(step, x);
        rows += 1;
    }
    let truth = states_csv::read(states).map_err(|e| read(states, &e))?;
    let config = ObserverConfig::default();
    let break_hz = config.road_break * run.speed;
    let vehicle = Vehicle::default();
    let gradients: [[f64; 8]; 4] =
        std::array::from_fn(|c| suspd::design_model::corner_gradient(&vehicle, c));
    let deflection =
        |x: &[f64; 16], c: usize| -> f64 { (0..8).map(|j| gradients[c][j] * x[j]).sum() };

    let mut high_pass = HighPass::new(break_hz, run.dt);
    let (mut sq_error, mut sq_deflection, mut n) = ([0.0; 16], [0.0; 4], 0u64);
    for row in &truth {
        let x = StateRow::state(row);
        let filtered = high_pass.next(&x);
        if row.t < SCORED_FROM_S {
            continue;
        }
        // A row is the car at `t`, the state the set of step t / dt was sampled from.
        let step = (row.t / run.dt).round() as u32;
        let Some(estimate) = by_step.get(&step) else {
            continue;
        };
        for i in 0..16 {
            sq_error[i] += (estimate[i] - filtered[i]).powi(2);
        }
        for (c, sq) in sq_deflection.iter_mut().enumerate() {
            *sq += (deflection(estimate, c) - deflection(&x, c)).powi(2);
        }
        n += 1;
    }
    if n == 0 {
        return Err(EstimationError::NoOverlap);
    }
    let passive = passive_rms(run, break_hz)?;
    let rms = |sq: f64| (sq / n as f64).sqrt();
    Ok(Estimation {
        rows,
        dropped,
        scored_cycles: n,
        road_break_cycles_per_m: config.road_break,
        states: STATE_COLUMNS
            .iter()
            .enumerate()
            .map(|(i, name)| StateEstimate {
                state: name.to_string(),
                rms_error: rms(sq_error[i]),
                passive_rms: passive[i],
                percent_of_passive: 100.0 * rms(sq_error[i]) / passive[i],
            })
            .collect(),
        deflection_rms_error_m: sq_deflection.map(rms),
    })
}

/// The passive car (zero actuator force) on the run's road: RMS of each high-passed state
/// from [`SCORED_FROM_S`], sampled once a control period as states.csv is.
fn passive_rms(run: RunOf<'_>, break_hz: f64) -> Result<[f64; 16], EstimationError> {
    let params = CarParams::default();
    let g = &params.geometry;
    let road = run.road.parse::<RoadSpec>()?.build(
        Drive {
            speed: run.speed,
            duration: run.duration,
            seed: run.seed,
        },
        g.cg_to_front_axle + g.cg_to_rear_axle,
    )?;
    let mut sim = Simulation::new(Car::new(params.clone()), road);
    let mut high_pass = HighPass::new(break_hz, run.dt);
    let (mut sq, mut n) = ([0.0; 16], 0.0);
    let cycles = (run.duration / run.dt).round() as u64;
    for k in 1..=cycles {
        sim.command(ActuatorCommand::ZERO_FORCE);
        sim.run_until(k as f64 * run.dt);
        let filtered = high_pass.next(sim.state());
        if sim.time() >= SCORED_FROM_S {
            for i in 0..16 {
                sq[i] += filtered[i].powi(2);
            }
            n += 1.0;
        }
    }
    Ok(sq.map(|s| (s / f64::max(n, 1.0)).sqrt()))
}
