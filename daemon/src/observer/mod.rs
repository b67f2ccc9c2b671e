//! The state observer: a steady-state discrete Kalman filter that turns the SENSOR group
//! (ride heights, hub accelerometers, body IMU, seat sensors) into the full state the laws
//! read. Pure code beside the laws: no threads, no IO, and after start-up no allocation;
//! one cycle is a fixed matrix-vector product.
//!
//! The road under each wheel is a state, modelled as first-order Gauss-Markov with a break at
//! `road_break` cycles/m at the vehicle's speed: an ISO 8608 road (an integrated white
//! noise) would leave the car's mean heave, pitch and roll undetectable from these sensors.
//! The displacements the laws get are therefore relative to the road's slow mean (a drift
//! below about 0.2 Hz at 20 m/s). Gains are made at start-up for a table of speeds and
//! picked by the nearest speed.

pub mod config;
pub mod frozen;
pub mod gains;
pub mod innovation;
pub mod model;
pub mod rate_positions;
pub mod riccati;

use nalgebra::SVector;

pub use config::ObserverConfig;
use frozen::FrozenReadings;
use gains::{Gain, GainError, GainSet};
use innovation::{Change, InnovationMonitor};
use model::{DiscreteModel, NX, NY};
use rate_positions::RatePositions;

use crate::design_model::{corner_gradient, M};
use crate::measurement::{Command, CornerMode, Measurement};
use crate::vehicle::Vehicle;

/// The speeds gains are made for, m/s; the nearest to the vehicle's speed is used.
pub const TABLE_SPEEDS: [f64; 7] = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0];

/// A reading this many periods or more after the last pauses the innovation tests (see
/// [`innovation::InnovationMonitor::after_gap`]): two missing sets are bridged as usual.
pub const GAP_TEST_PAUSE_PERIODS: u32 = 3;

/// One reading of every sensor, in the SENSOR group's signal order (see [`model::sensor`]).
pub type SensorReading = [f64; NY];

/// A configuration the observer cannot be built from.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObserverError {
    /// A value out of range.
    #[error("observer.{key} = {value}: {rule}")]
    Invalid {
        /// Key in `[observer]`.
        key: &'static str,
        /// Value given.
        value: f64,
        /// What it must be.
        rule: &'static str,
    },
    /// A sensor name that is not one of ours.
    #[error(transparent)]
    UnknownSensor(#[from] config::UnknownSensor),
    /// The sensors cannot observe the car at some speed of the table.
    #[error(
        "observer: at {speed} m/s {cause}: these sensors and noise figures cannot observe the car"
    )]
    Design {
        /// m/s.
        speed: f64,
        /// What failed (in the message, so not also a source: a chain would say it twice).
        cause: GainError,
    },
}

/// How the estimate of this cycle was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimateStatus {
    /// Updated with every sensor not flagged.
    Updated,
    /// No reading this cycle: predicted from the model and the commands.
    Predicted,
    /// The sensors left cannot observe the car (two flagged, or one whose set has no gain).
    Unobservable,
}

/// What the observer made of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The state for the laws.
    pub measurement: Measurement,
    /// How it was made.
    pub status: EstimateStatus,
    /// A sensor flagged or cleared this cycle.
    pub change: Change,
}

#[derive(Debug, Clone)]
struct SpeedDesign {
    speed: f64,
    model: DiscreteModel,
    gains: GainSet,
}

/// The observer.
#[derive(Debug, Clone)]
pub struct Observer {
    table: Vec<SpeedDesign>,
    current: usize,
    x: SVector<f64, NX>,
    /// What the last update's accelerometers add to the next prior (L ν).
    carry: SVector<f64, NX>,
    input: SVector<f64, M>,
    monitor: InnovationMonitor,
    frozen: FrozenReadings,
    rate_positions: RatePositions,
    nominal_damping: f64,
    pause_deflection: f64,
    deflection_rate: [[f64; 8]; 4],
    predicted_cycles: u64,
    fallback_speed: f64,
}

impl Observer {
    /// Gains for every speed of the table at control period `dt`, the filter at rest.
    pub fn new(config: &ObserverConfig, vehicle: &Vehicle, dt: f64) -> Result<Self, ObserverError> {
        config
            .check()
            .map_err(|(key, value, rule)| ObserverError::Invalid { key, value, rule })?;
        config.fitted()?;
        let table = TABLE_SPEEDS
            .iter()
            .map(|&speed| {
                let model = DiscreteModel::new(vehicle, config, speed, dt);
                let gains =
                    GainSet::new(&model).map_err(|cause| ObserverError::Design { speed, cause })?;
                Ok(SpeedDesign {
                    speed,
                    model,
                    gains,
                })
            })
            .collect::<Result<Vec<_>, ObserverError>>()?;
        let mut observer = Observer {
            table,
            current: 0,
            x: SVector::zeros(),
            carry: SVector::zeros(),
            input: SVector::zeros(),
            monitor: InnovationMonitor::new(
                config.chi2_window,
                config.chi2_threshold,
                config.chi2_ride_threshold,
                config.chi2_peer_ratio,
                config.chi2_clear_cycles,
                config.chi2_start_cycles,
            ),
            frozen: FrozenReadings::new(config.frozen_cycles, config.frozen_motion_per_sensor()),
            rate_positions: RatePositions::new(vehicle, config.position_high_pass, dt),
            nominal_damping: vehicle.damping,
            pause_deflection: config.chi2_pause_travel * vehicle.rattle_space,
            deflection_rate: std::array::from_fn(|c| corner_gradient(vehicle, c)),
            predicted_cycles: 0,
            fallback_speed: config.fallback_speed,
        };
        observer.set_speed(config.fallback_speed);
        Ok(observer)
    }

    /// The vehicle's speed, m/s: the gains of the nearest table speed from now on.
    pub fn set_speed(&mut self, speed: f64) {
        if !speed.is_finite() {
            return;
        }
        let nearest = (0..self.table.len())
            .min_by(|&a, &b| {
                let da = (self.table[a].speed - speed).abs();
                let db = (self.table[b].speed - speed).abs();
                da.total_cmp(&db)
            })
            .unwrap_or(0);
        self.current = nearest;
    }

    /// The speed assumed without VEHICLE_SPEED frames (`observer.fallback_speed`), m/s.
    pub fn fallback_speed(&self) -> f64 {
        self.fallback_speed
    }

    /// The table speed whose gains are in use, m/s.
    pub fn design_speed(&self) -> f64 {
        self.table[self.current].speed
    }

    /// Back to rest, every flag cleared (failsafe, restart of the bench).
    pub fn reset(&mut self) {
        self.x = SVector::zeros();
        self.carry = SVector::zeros();
        self.input = SVector::zeros();
        self.monitor.reset();
        self.frozen.restart();
        self.rate_positions.reset();
    }

    /// Sensors flagged now, in [`model::sensor`] order.
    pub fn flagged(&self) -> &[bool; NY] {
        self.monitor.flagged()
    }

    /// Flags raised so far, per sensor.
    pub fn flag_counts(&self) -> &[u64; NY] {
        self.monitor.flag_counts()
    }

    /// Each sensor's χ² window sum now.
    pub fn chi2_sums(&self) -> &[f64; NY] {
        self.monitor.sums()
    }

    /// Cycles predicted through without a reading.
    pub fn predicted_cycles(&self) -> u64 {
        self.predicted_cycles
    }

    /// The full filter state: 16 car states, 5 actuator forces, 4 road heights, 3 biases.
    pub fn state(&self) -> &SVector<f64, NX> {
        &self.x
    }

    fn gain(&self) -> Option<&Gain> {
        let gains = &self.table[self.current].gains;
        let flagged = self.monitor.flagged();
        let mut out = flagged
            .iter()
            .enumerate()
            .filter(|(_, f)| **f)
            .map(|(i, _)| i);
        match (out.next(), out.next()) {
            (None, _) => Some(&gains.all),
            (Some(i), None) => gains.without[i].as_ref(),
            (Some(_), Some(_)) => None,
        }
    }

    /// One cycle: predict from the last command, then update with `reading` when there is
    /// one (its χ² tests first).
    pub fn step(&mut self, reading: Option<&SensorReading>) -> Estimate {
        match reading {
            Some(y) => self.step_after(y, 1),
            None => {
                self.x = self.predicted();
                self.carry = SVector::zeros();
                self.predicted_cycles += 1;
                self.rate_positions.advance(&self.car_states(), 1);
                self.estimate(EstimateStatus::Predicted, Change::None)
            }
        }
    }

    fn predicted(&self) -> SVector<f64, NX> {
        let design = &self.table[self.current];
        design.model.phi * self.x + design.model.gamma * self.input + self.carry
    }

    /// A reading taken `periods` control periods after the one the estimate stands at:
    /// predicted through the periods between (the sets of those periods were late or
    /// lost), then updated. 0 updates the estimate where it stands (a set completed after
    /// the observer had predicted through it).
    pub fn step_after(&mut self, y: &SensorReading, periods: u32) -> Estimate {
        let design = &self.table[self.current];
        let mut prior = self.x;
        for period in 0..periods {
            prior = design.model.phi * prior + design.model.gamma * self.input;
            if period == 0 {
                prior += self.carry;
            }
        }
        self.predicted_cycles += u64::from(periods.saturating_sub(1));
        if periods > GAP_TEST_PAUSE_PERIODS {
            self.monitor.after_gap(periods);
        }
        if periods != 1 {
            // Readings a period apart are compared for a frozen one; these are not.
            self.frozen.restart();
        }
        let predicted = design.model.c * prior;
        let nu: [f64; NY] = std::array::from_fn(|i| y[i] - predicted[i]);
        let fitted = design.model.fitted;
        let unflagged: [bool; NY] =
            std::array::from_fn(|i| fitted[i] && !self.monitor.flagged()[i]);
        let frozen = self
            .frozen
            .observe(y, &std::array::from_fn(|i| predicted[i]), &unflagged);
        let variance = match self.gain() {
            Some(g) => g.innovation_variance,
            None => design.gains.all.innovation_variance,
        };
        let z2: [f64; NY] = std::array::from_fn(|i| nu[i] * nu[i] / variance[i]);
        // Near the bump stops the linear model is not the car: no test there.
        let near_stops = y[model::sensor::RIDE..model::sensor::RIDE + 4]
            .iter()
            .any(|d| d.abs() > self.pause_deflection);
        let freezing = (0..NY).any(|i| unflagged[i] && self.frozen.is_freezing(i));
        let change = if let Some(i) = frozen {
            self.monitor.flag_frozen(i)
        } else if near_stops {
            self.monitor.pause();
            Change::None
        } else {
            self.monitor.observe(&z2, &fitted, !freezing)
        };
        for i in 0..NY {
            if self.monitor.flagged()[i] && self.frozen.is_frozen(i) {
                self.monitor.hold(i);
            }
        }
        let (status, gain) = match self.gain() {
            Some(g) => (EstimateStatus::Updated, g),
            // The loop is in failsafe: the full gain on every sensor keeps the filter stable
            // (a gain with a column zeroed is not), so a sensor that recovers can clear.
            None => (EstimateStatus::Unobservable, &design.gains.all),
        };
        let nu = SVector::from(nu);
        let (correction, carry) = (gain.k * nu, gain.l * nu);
        self.x = prior + correction;
        self.carry = carry;
        self.rate_positions.advance(&self.car_states(), periods);
        self.estimate(status, change)
    }

    fn car_states(&self) -> [f64; 16] {
        std::array::from_fn(|i| self.x[i])
    }

    fn estimate(&self, status: EstimateStatus, change: Change) -> Estimate {
        let mut x = self.car_states();
        self.rate_positions.apply(&mut x);
        Estimate {
            measurement: Measurement::from_state_vector(&x),
            status,
            change,
        }
    }

    /// The command sent this cycle: the force the actuators are asked for until the next.
    /// Damping commands become the force they add to the nominal damper at the estimated
    /// deflection rate.
    pub fn set_input(&mut self, command: &Command) {
        for corner in 0..4 {
            self.input[corner] = match command.mode {
                CornerMode::Force => command.corners[corner],
                CornerMode::Damping => {
                    let g = &self.deflection_rate[corner];
                    let rate: f64 = (0..8).map(|j| g[j] * self.x[8 + j]).sum();
                    -(command.corners[corner] - self.nominal_damping) * rate
                }
            };
        }
        self.input[4] = command.seat;
    }
}
