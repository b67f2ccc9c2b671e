//! The `[observer]` table: what the filter assumes about the road, the model's errors and the
//! sensors. Sensor figures default to the datasheet magnitudes the emulator's sensors carry;
//! the road to an ISO 8608 class C road.

use serde::{Deserialize, Serialize};

/// Observer settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverConfig {
    /// m³: the road's displacement PSD at n0 = 0.1 cycles/m (ISO 8608 Gd(n0); class C 256e-6).
    pub road_roughness: f64,
    /// cycles/m: the low-frequency break of the road model (first-order Gauss-Markov).
    pub road_break: f64,
    /// N: σ per cycle of the force the linear model misses at each corner and at the seat
    /// (progressive springs, asymmetric dampers, friction, the actuators' rate limit); the
    /// accelerometers feel it at once, so it is in their noise too.
    pub unmodelled_force: f64,
    /// N/√s: random walk of the slowly varying force at each corner the linear model misses
    /// (the mean force of asymmetric dampers, which grows with the road's roughness).
    pub force_bias_walk: f64,
    /// N/√s: the same at the seat.
    pub seat_force_bias_walk: f64,
    /// m: σ of each ride-height and of the seat deflection sensor.
    pub ride_height_noise: f64,
    /// m/s²: σ of each hub accelerometer.
    pub hub_accel_noise: f64,
    /// m/s²: σ of the body IMU's vertical accelerometer.
    pub body_accel_noise: f64,
    /// m/s²/√s: random walk of its bias.
    pub body_accel_bias_walk: f64,
    /// rad/s: σ of the pitch and roll rate gyros.
    pub gyro_noise: f64,
    /// rad/s/√s: random walk of their biases the filter assumes. Far above a gyro's own
    /// (1e-5): the steady-state filter has no start-up transient, so this is what lets it
    /// learn a gyro's initial bias (up to 2 mrad/s); at 1e-5 a law holding the estimated
    /// attitude turned the body at the unlearnt bias.
    pub gyro_bias_walk: f64,
    /// m/s²: σ of the seat accelerometer.
    pub seat_accel_noise: f64,
    /// The sensors the car has, by name (`ride_fl`..`ride_rr`, `hub_fl`..`hub_rr`,
    /// `body_accel`, `pitch_rate`, `roll_rate`, `seat_accel`, `seat_deflection`); all of them
    /// by default.
    pub sensors: Vec<String>,
    /// m/s: the speed assumed until a VEHICLE_SPEED frame arrives (and when they stop).
    pub fallback_speed: f64,
    /// Cycles over which each sensor's normalised innovations are summed for its χ² test.
    pub chi2_window: usize,
    /// The sum above which a sensor is flagged (χ² with `chi2_window` degrees of freedom
    /// would pass it with probability far below one in a billion).
    pub chi2_threshold: f64,
    /// The ride heights' threshold: lower, since a rough stretch of road raises all four
    /// corners (`chi2_peer_ratio` keeps that from a flag) and near the bump stops, where a
    /// single-wheel bump raises one, there is no test (`chi2_pause_travel`).
    pub chi2_ride_threshold: f64,
    /// A ride height or hub accelerometer is flagged only when its sum is also this many
    /// times every other corner's.
    pub chi2_peer_ratio: f64,
    /// Cycles a flagged sensor's sum must stay below the threshold before it is used again.
    pub chi2_clear_cycles: u32,
    /// No test while a ride height reads beyond this share of the rattle space: the bump
    /// stops and progressive springs there are not in the linear model.
    pub chi2_pause_travel: f64,
    /// Cycles after a start or reset before the tests run: the filter starts from the car at
    /// rest on a flat road and needs this long to find the real one.
    pub chi2_start_cycles: u32,
    /// Readings exactly equal to the one before, this many in a row, while the filter's
    /// prediction of the sensor moves, flag it as stuck (0: no such test).
    pub frozen_cycles: u32,
    /// How far the prediction must move over such a run, in the sensor's σ plus its DBC
    /// resolution.
    pub frozen_motion: f64,
    /// Hz: the body's heave, pitch and roll positions the laws get are the filter's rates
    /// integrated and high-passed at this corner (0: the filter's own positions, which rest
    /// on the road model's slow mean and miss much of a single-wheel bump).
    pub position_high_pass: f64,
    /// Cycles of each stretch T of the kinematic parity test (the residuals span 2T).
    pub parity_stretch_cycles: usize,
    /// Cycles each reading is averaged over before the parity test.
    pub parity_smoothing_cycles: usize,
    /// The projection, in the residuals' spreads, over which the parity test names a sensor.
    pub parity_threshold: f64,
    /// Cycles in a row the projection must stay over it (0: no parity test).
    pub parity_persistence: u32,
    /// s: time constant of the residuals' slow mean (the accelerometers' offsets).
    pub parity_mean_time: f64,
    /// s: time constant of their spread.
    pub parity_spread_time: f64,
    /// How much of the estimated sampling error (accelerations that jump between samples)
    /// is added to the residuals' spreads: 1 the estimate, 0 none.
    pub parity_sampling_error: f64,
    /// How many times its usual square a residual's sampling error must pass before it
    /// widens the spread (at least 1): a bump's edge takes it far over, a hub reading half
    /// as much again (a gain error) about twice over its own part, which must not hide the
    /// fault behind itself.
    pub parity_sampling_over_usual: f64,
    /// s: the seat accelerometer's χ² test normalises its innovations by their own spread,
    /// learnt with this time constant (0: by the model's σ, which the seat's allowance for
    /// unmodelled force makes some two hundred times its innovations' RMS).
    pub seat_accel_spread_time: f64,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        ObserverConfig {
            road_roughness: 256e-6,
            road_break: 0.002,
            unmodelled_force: 500.0,
            force_bias_walk: 100.0,
            seat_force_bias_walk: 10.0,
            ride_height_noise: 0.0002,
            hub_accel_noise: 0.1,
            body_accel_noise: 0.02,
            body_accel_bias_walk: 1e-4,
            gyro_noise: 0.002,
            gyro_bias_walk: 1e-3,
            seat_accel_noise: 0.02,
            sensors: super::model::sensor::NAMES
                .iter()
                .map(|s| s.to_string())
                .collect(),
            fallback_speed: 20.0,
            chi2_window: 10,
            chi2_threshold: 200.0,
            chi2_ride_threshold: 100.0,
            chi2_peer_ratio: 3.0,
            chi2_clear_cycles: 500,
            chi2_start_cycles: 500,
            chi2_pause_travel: 0.6,
            frozen_cycles: 10,
            frozen_motion: 1.0,
            position_high_pass: 0.2,
            parity_stretch_cycles: 50,
            parity_smoothing_cycles: 10,
            parity_threshold: 7.0,
            parity_persistence: 5,
            parity_mean_time: 2.0,
            parity_spread_time: 10.0,
            parity_sampling_error: 1.0,
            parity_sampling_over_usual: 1.5,
            seat_accel_spread_time: 10.0,
        }
    }
}

/// A sensor name that is not one of ours.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("observer.sensors: no sensor {0:?} (sensors: {names})", names = super::model::sensor::NAMES.join(", "))]
pub struct UnknownSensor(pub String);

impl ObserverConfig {
    /// Which sensors are listed in `sensors`, in signal order.
    pub fn fitted(&self) -> Result<[bool; super::model::NY], UnknownSensor> {
        let mut fitted = [false; super::model::NY];
        for name in &self.sensors {
            let i = super::model::sensor::NAMES
                .iter()
                .position(|n| n == name)
                .ok_or_else(|| UnknownSensor(name.clone()))?;
            fitted[i] = true;
        }
        Ok(fitted)
    }

    /// Each sensor's σ, in the SENSOR group's signal order.
    pub fn sensor_noise(&self) -> [f64; super::model::NY] {
        let ride = self.ride_height_noise;
        let hub = self.hub_accel_noise;
        [
            ride,
            ride,
            ride,
            ride,
            hub,
            hub,
            hub,
            hub,
            self.body_accel_noise,
            self.gyro_noise,
            self.gyro_noise,
            self.seat_accel_noise,
            ride,
        ]
    }

    /// How far each sensor's prediction must move over a frozen run.
    pub fn frozen_motion_per_sensor(&self) -> [f64; super::model::NY] {
        let sigma = self.sensor_noise();
        std::array::from_fn(|i| self.frozen_motion * (sigma[i] + super::model::RESOLUTION[i]))
    }

    /// The first value that cannot be used, as `(key, value, rule)`.
    pub fn check(&self) -> Result<(), (&'static str, f64, &'static str)> {
        let positive = [
            ("road_roughness", self.road_roughness),
            ("road_break", self.road_break),
            ("unmodelled_force", self.unmodelled_force),
            ("force_bias_walk", self.force_bias_walk),
            ("seat_force_bias_walk", self.seat_force_bias_walk),
            ("ride_height_noise", self.ride_height_noise),
            ("hub_accel_noise", self.hub_accel_noise),
            ("body_accel_noise", self.body_accel_noise),
            ("body_accel_bias_walk", self.body_accel_bias_walk),
            ("gyro_noise", self.gyro_noise),
            ("gyro_bias_walk", self.gyro_bias_walk),
            ("seat_accel_noise", self.seat_accel_noise),
            ("fallback_speed", self.fallback_speed),
            ("chi2_threshold", self.chi2_threshold),
            ("chi2_ride_threshold", self.chi2_ride_threshold),
            ("chi2_peer_ratio", self.chi2_peer_ratio),
            ("chi2_pause_travel", self.chi2_pause_travel),
            ("frozen_motion", self.frozen_motion),
            ("parity_threshold", self.parity_threshold),
            ("parity_mean_time", self.parity_mean_time),
            ("parity_spread_time", self.parity_spread_time),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err((key, v, "must be a finite number above zero"));
            }
        }
        let at_least = [
            (
                "parity_sampling_over_usual",
                self.parity_sampling_over_usual,
                1.0,
                "must be a finite number, 1 or above",
            ),
            (
                "parity_sampling_error",
                self.parity_sampling_error,
                0.0,
                "must be a finite number, zero or above",
            ),
            (
                "position_high_pass",
                self.position_high_pass,
                0.0,
                "must be a finite number, zero or above",
            ),
            (
                "seat_accel_spread_time",
                self.seat_accel_spread_time,
                0.0,
                "must be a finite number, zero or above",
            ),
        ];
        for (key, v, least, rule) in at_least {
            if !(v.is_finite() && v >= least) {
                return Err((key, v, rule));
            }
        }
        for (key, v) in [
            ("parity_stretch_cycles", self.parity_stretch_cycles),
            ("parity_smoothing_cycles", self.parity_smoothing_cycles),
        ] {
            if !(1..=1000).contains(&v) {
                return Err((key, v as f64, "must lie in 1..=1000 cycles"));
            }
        }
        if !(1..=1000).contains(&self.chi2_window) {
            return Err((
                "chi2_window",
                self.chi2_window as f64,
                "must lie in 1..=1000 cycles",
            ));
        }
        Ok(())
    }
}
