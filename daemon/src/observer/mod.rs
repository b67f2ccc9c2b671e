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
pub mod corner_blame;
pub mod frozen;
pub mod gains;
pub mod innovation;
pub mod isolation;
pub mod learnt_spread;
pub mod model;
pub mod parity;
pub mod rate_positions;
pub mod riccati;
pub mod triangle_sums;

use nalgebra::SVector;

pub use config::ObserverConfig;
use corner_blame::CornerHistory;
use frozen::FrozenReadings;
use gains::{Gain, GainError, GainSet};
use innovation::{Change, InnovationMonitor};
use isolation::{IsolationSettings, ParityIsolation, Suspect};
use learnt_spread::LearntSpread;
use model::{sensor, DiscreteModel, NX, NY};
use parity::KinematicParity;
use rate_positions::RatePositions;

use crate::design_model::{corner_gradient, M};
use crate::measurement::{Command, CornerMode, Measurement};
use crate::vehicle::Vehicle;

/// The speeds gains are made for, m/s; the nearest to the vehicle's speed is used.
pub const TABLE_SPEEDS: [f64; 7] = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0];

/// A reading this many periods or more after the last pauses the innovation tests (see
/// [`innovation::InnovationMonitor::after_gap`]): two missing sets are bridged as usual.
pub const GAP_TEST_PAUSE_PERIODS: u32 = 3;
const GAP_TEST_PAUSE_PERIODS_U64: u64 = GAP_TEST_PAUSE_PERIODS as u64;

/// How many times less one of a corner's sensors' faults must leave of its parity residual
/// than the other's to be named at once.
const CORNER_DECISIVE: f64 = 1.5;

/// Cycles a corner's suspect waits for that before the better fit is named.
const CORNER_WAIT_CYCLES: u32 = 25;

/// The kinematic parity test: its residuals, the suspect they point to, and the corners'
/// history that tells a corner's two sensors apart.
#[derive(Debug, Clone)]
struct ParityTest {
    parity: KinematicParity,
    isolation: ParityIsolation,
    corners: CornerHistory,
    /// The share of the estimated sampling error added to the spreads.
    sampling_error: f64,
}

/// The kinematic parity test of `config` for `vehicle` at control period `dt`.
fn parity_test(config: &ObserverConfig, vehicle: &Vehicle, dt: f64) -> ParityTest {
    let smoothing = config.parity_smoothing_cycles;
    // The ride heights' noise in a second difference of readings averaged over `smoothing`.
    let floor = (6.0 / smoothing as f64).sqrt() * config.ride_height_noise;
    let settings = IsolationSettings {
        threshold: config.parity_threshold,
        persistence: config.parity_persistence,
        mean_time: config.parity_mean_time,
        spread_time: config.parity_spread_time,
        spread_floor: [floor; parity::NR],
        sampling_over_usual: config.parity_sampling_over_usual,
    };
    ParityTest {
        parity: KinematicParity::new(
            vehicle,
            config.parity_stretch_cycles,
            smoothing,
            config.chi2_pause_travel * vehicle.rattle_space,
            dt,
        ),
        isolation: ParityIsolation::new(
            settings,
            vehicle.corner_xy(),
            (vehicle.seat_x, vehicle.seat_y),
            dt,
        ),
        corners: CornerHistory::new(config.parity_stretch_cycles, dt),
        sampling_error: config.parity_sampling_error,
    }
}

/// A sensor the parity test flagged stays flagged while its suspect's projection stays over
/// half the threshold; once the monitor clears it, the parity test's flag is gone too.
fn hold_parity_flag(
    monitor: &mut InnovationMonitor,
    parity_flag: &mut Option<(usize, Suspect)>,
    isolation: Option<&ParityIsolation>,
    threshold: f64,
) {
    let Some((i, suspect)) = *parity_flag else {
        return;
    };
    if !monitor.flagged()[i] {
        *parity_flag = None;
        return;
    }
    let half = 0.5 * threshold;
    if isolation.is_some_and(|p| p.projection(suspect) > half * half) {
        monitor.hold(i);
    }
}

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
    /// The kinematic parity test, when every sensor is fitted and it is on.
    parity: Option<ParityTest>,
    /// The sensor the parity test flagged, and as what, while it is flagged.
    parity_flag: Option<(usize, Suspect)>,
    /// A corner's suspect not yet named, and the cycles it has waited.
    parity_pending: Option<(Suspect, u32)>,
    /// Control periods since start (predicted ones too), and the one the parity test last read.
    cycle: u64,
    parity_cycle: Option<u64>,
    rate_positions: RatePositions,
    nominal_damping: f64,
    pause_deflection: f64,
    deflection_rate: [[f64; 8]; 4],
    predicted_cycles: u64,
    fallback_speed: f64,
    parity_threshold: f64,
    /// The seat accelerometer's learnt innovation spread, when its test uses one.
    seat_accel_spread: Option<LearntSpread>,
}

impl Observer {
    /// Gains for every speed of the table at control period `dt`, the filter at rest.
    pub fn new(config: &ObserverConfig, vehicle: &Vehicle, dt: f64) -> Result<Self, ObserverError> {
        config
            .check()
            .map_err(|(key, value, rule)| ObserverError::Invalid { key, value, rule })?;
        let fitted = config.fitted()?;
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
            parity: (config.parity_persistence > 0 && fitted.iter().all(|f| *f))
                .then(|| parity_test(config, vehicle, dt)),
            parity_flag: None,
            parity_pending: None,
            seat_accel_spread: (config.seat_accel_spread_time > 0.0).then(|| {
                let own = config.seat_accel_noise.powi(2)
                    + model::RESOLUTION[sensor::SEAT_ACCEL].powi(2) / 12.0;
                LearntSpread::new(config.seat_accel_spread_time, dt, own)
            }),
            cycle: 0,
            parity_cycle: None,
            rate_positions: RatePositions::new(vehicle, config.position_high_pass, dt),
            nominal_damping: vehicle.damping,
            pause_deflection: config.chi2_pause_travel * vehicle.rattle_space,
            deflection_rate: std::array::from_fn(|c| corner_gradient(vehicle, c)),
            predicted_cycles: 0,
            fallback_speed: config.fallback_speed,
            parity_threshold: config.parity_threshold,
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
        if let Some(test) = self.parity.as_mut() {
            test.parity.restart();
            test.isolation.reset();
            test.corners.restart();
        }
        self.parity_flag = None;
        self.parity_pending = None;
        self.parity_cycle = None;
        if let Some(spread) = self.seat_accel_spread.as_mut() {
            spread.reset();
        }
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

    /// Each parity suspect's squared projection in the last cycle, in spreads squared (see
    /// [`isolation::SUSPECTS`]), when the parity test runs.
    pub fn parity_projections(&self) -> Option<&[f64; 8]> {
        self.parity
            .as_ref()
            .map(|test| test.isolation.projections())
    }

    /// The parity test's largest projection that explained its point, in spreads, since
    /// start (0 without the test).
    pub fn parity_peak(&self) -> f64 {
        self.parity.as_ref().map_or(0.0, |t| t.isolation.peak())
    }

    /// What a ride height's and a hub's fault leave of a corner's parity residual (see
    /// [`corner_blame`]).
    pub fn corner_fits(&self, corner: usize) -> Option<(f64, f64)> {
        self.parity.as_ref().and_then(|t| t.corners.fits(corner))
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
                self.cycle += 1;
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
        self.cycle += u64::from(periods);
        let suspect = self.parity_step(y);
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
        let mut variance = match self.gain() {
            Some(g) => g.innovation_variance,
            None => design.gains.all.innovation_variance,
        };
        if let Some(spread) = self.seat_accel_spread.as_mut() {
            let i = sensor::SEAT_ACCEL;
            variance[i] = spread.variance();
            if unflagged[i] && self.monitor.sums()[i] <= self.monitor.threshold_of(i) {
                spread.observe(nu[i]);
            }
        }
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
        let change = self.corner_retold(change);
        let may_flag = self.monitor.testing() && !self.monitor.flagged().iter().any(|f| *f);
        let named = self.parity_named(suspect, may_flag && change == Change::None);
        let change = match named {
            Some((i, suspect)) => {
                self.parity_flag = Some((i, suspect));
                self.monitor.flag_by_parity(i)
            }
            None => change,
        };
        let design = &self.table[self.current];
        for i in 0..NY {
            if self.monitor.flagged()[i] && self.frozen.is_frozen(i) {
                self.monitor.hold(i);
            }
        }
        hold_parity_flag(
            &mut self.monitor,
            &mut self.parity_flag,
            self.parity.as_ref().map(|test| &test.isolation),
            self.parity_threshold,
        );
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

    /// The parity test on this cycle's reading. The cycles since the last reading take this
    /// one (a missed set or two is a small error in sums over 100 ms); after a longer gap
    /// the sums start again.
    fn parity_step(&mut self, y: &SensorReading) -> Option<Suspect> {
        let test = self.parity.as_mut()?;
        let since = self
            .parity_cycle
            .map_or(u64::MAX, |c| self.cycle.saturating_sub(c));
        self.parity_cycle = Some(self.cycle);
        let repeats = match since {
            0 => return None,
            1..=GAP_TEST_PAUSE_PERIODS_U64 => since,
            _ => {
                test.parity.restart();
                test.corners.restart();
                1
            }
        };
        let mut found = None;
        for _ in 0..repeats {
            let Some(r) = test.parity.observe(y) else {
                // Filling up, or a clipped reading: the fits need consecutive cycles.
                test.corners.restart();
                continue;
            };
            let averaged = test.parity.averaged();
            let centred = test.isolation.centred(&r);
            test.corners.push(
                std::array::from_fn(|c| averaged[sensor::RIDE + c]),
                std::array::from_fn(|c| averaged[sensor::HUB + c]),
                std::array::from_fn(|c| centred[c]),
            );
            let sampling_error = test
                .parity
                .sampling_error()
                .map(|e| e * test.sampling_error);
            found = test.isolation.observe(&r, &sampling_error).or(found);
        }
        found
    }

    /// A χ² flag on one of a corner's two sensors while the corner's parity residual is over
    /// the threshold goes to the other when the other's fault fits the residual clearly
    /// better: a hub's gain error, which the filter follows, can first raise the ride
    /// height's innovations.
    fn corner_retold(&mut self, change: Change) -> Change {
        let Change::Flagged(i) = change else {
            return change;
        };
        let Some(test) = self.parity.as_ref() else {
            return change;
        };
        let (ride, hub) = (sensor::RIDE..sensor::RIDE + 4, sensor::HUB..sensor::HUB + 4);
        let corner = if ride.contains(&i) {
            i - sensor::RIDE
        } else if hub.contains(&i) {
            i - sensor::HUB
        } else {
            return change;
        };
        let threshold2 = self.parity_threshold * self.parity_threshold;
        if test.isolation.projection(Suspect::Corner(corner)) <= threshold2 {
            return change;
        }
        let other = match test.corners.fits(corner) {
            Some((r, h)) if i == sensor::RIDE + corner && h * CORNER_DECISIVE < r => {
                sensor::HUB + corner
            }
            Some((r, h)) if i == sensor::HUB + corner && r * CORNER_DECISIVE < h => {
                sensor::RIDE + corner
            }
            _ => return change,
        };
        self.parity_flag = Some((other, Suspect::Corner(corner)));
        self.monitor.reassign(i, other)
    }

    /// The sensor a parity suspect names, now or (a corner's two sensors alike so far) some
    /// cycles later, while its projection stays over the threshold and `may_flag` holds.
    /// A corner's ride height and hub accelerometer move its residual alike, as the seat's
    /// two sensors move the seat's: the one whose χ² sum is over its threshold (its reading
    /// disagrees with the filter too) is named; else at a corner the one whose fault's shape
    /// in time fits the residual clearly better ([`corner_blame`]), the better after
    /// [`CORNER_WAIT_CYCLES`]; at the seat the accelerometer (the filter takes an
    /// accelerometer's error up into its slow states).
    fn parity_named(
        &mut self,
        suspect: Option<Suspect>,
        may_flag: bool,
    ) -> Option<(usize, Suspect)> {
        if !may_flag {
            self.parity_pending = None;
            return None;
        }
        let (suspect, waited) = match (suspect, self.parity_pending) {
            (Some(s), _) => (s, 0),
            (None, Some((s, waited))) => (s, waited + 1),
            (None, None) => return None,
        };
        self.parity_pending = None;
        let test = self.parity.as_ref()?;
        let threshold2 = self.parity_threshold * self.parity_threshold;
        if test.isolation.projection(suspect) <= threshold2 {
            return None;
        }
        let disagrees = |i: usize| self.monitor.sums()[i] > self.monitor.threshold_of(i);
        let i = match suspect {
            Suspect::Corner(c) if disagrees(sensor::RIDE + c) => sensor::RIDE + c,
            Suspect::Corner(c) => match test.corners.fits(c) {
                Some((ride, hub)) if ride * CORNER_DECISIVE < hub => sensor::RIDE + c,
                Some((ride, hub)) if hub * CORNER_DECISIVE < ride => sensor::HUB + c,
                Some((ride, hub)) if waited >= CORNER_WAIT_CYCLES => {
                    if ride < hub {
                        sensor::RIDE + c
                    } else {
                        sensor::HUB + c
                    }
                }
                _ => {
                    self.parity_pending = Some((suspect, waited));
                    return None;
                }
            },
            Suspect::Seat if disagrees(sensor::SEAT_DEFLECTION) => sensor::SEAT_DEFLECTION,
            Suspect::Seat => sensor::SEAT_ACCEL,
            Suspect::BodyAccel => sensor::BODY_ACCEL,
            Suspect::PitchRate => sensor::PITCH_RATE,
            Suspect::RollRate => sensor::ROLL_RATE,
        };
        Some((i, suspect))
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
