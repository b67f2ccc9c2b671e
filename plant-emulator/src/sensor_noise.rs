//! The chassis sensors as a production car has them: white noise, a fixed offset per sensor,
//! bias random walks on the IMU, and the DBC's quantisation (applied by the encoder). One
//! seeded draw sequence per run: the same seed gives the same readings on the in-process loop
//! and over any bus, because the readings are drawn once per sample step, however often the
//! frames are sent.

use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::sensor_faults::{FaultPlan, Sensor};
use crate::sensors::Sensed;

/// The `[sensors]` table of the params file: standard deviations and offset bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorParams {
    /// Seed of every draw (offsets, initial biases, noise).
    pub seed: u64,
    /// m, white noise σ of each ride-height (suspension deflection) and seat deflection sensor.
    pub ride_height_noise: f64,
    /// m, each deflection sensor's fixed offset is drawn uniformly in ± this.
    pub ride_height_offset: f64,
    /// m/s², white noise σ of each hub accelerometer.
    pub hub_accel_noise: f64,
    /// m/s², each hub accelerometer's fixed offset is drawn uniformly in ± this.
    pub hub_accel_offset: f64,
    /// m/s², white noise σ of the body IMU's vertical acceleration.
    pub body_accel_noise: f64,
    /// m/s²/√s, random walk of the body accelerometer's bias (from zero).
    pub body_accel_bias_walk: f64,
    /// rad/s, white noise σ of the pitch and roll rate gyros.
    pub gyro_noise: f64,
    /// rad/s, each gyro's initial bias is drawn uniformly in ± this.
    pub gyro_initial_bias: f64,
    /// rad/s/√s, random walk of each gyro's bias.
    pub gyro_bias_walk: f64,
    /// m/s², white noise σ of the seat accelerometer.
    pub seat_accel_noise: f64,
}

impl SensorParams {
    /// The values that must be finite and zero or above, by dotted key.
    pub fn checks(&self) -> [(&'static str, f64); 10] {
        [
            ("sensors.ride_height_noise", self.ride_height_noise),
            ("sensors.ride_height_offset", self.ride_height_offset),
            ("sensors.hub_accel_noise", self.hub_accel_noise),
            ("sensors.hub_accel_offset", self.hub_accel_offset),
            ("sensors.body_accel_noise", self.body_accel_noise),
            ("sensors.body_accel_bias_walk", self.body_accel_bias_walk),
            ("sensors.gyro_noise", self.gyro_noise),
            ("sensors.gyro_initial_bias", self.gyro_initial_bias),
            ("sensors.gyro_bias_walk", self.gyro_bias_walk),
            ("sensors.seat_accel_noise", self.seat_accel_noise),
        ]
    }

    /// The white noise σ of a sensor, in its unit (the size of a 10 σ bias-step fault).
    pub fn sigma(&self, sensor: Sensor) -> f64 {
        match sensor {
            Sensor::RideHeight(_) | Sensor::SeatDeflection => self.ride_height_noise,
            Sensor::HubAccel(_) => self.hub_accel_noise,
            Sensor::BodyAccel => self.body_accel_noise,
            Sensor::PitchRate | Sensor::RollRate => self.gyro_noise,
            Sensor::SeatAccel => self.seat_accel_noise,
        }
    }
}

/// Whether the sensors add their errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SensorNoise {
    /// Noise, offsets and biases as the params file gives them.
    #[default]
    On,
    /// Ideal sensors: the model's own quantities (faults still apply).
    Off,
}

/// The sensors of one car: their fixed offsets, their drifting biases and their faults.
#[derive(Debug, Clone)]
pub struct SensorModel {
    params: SensorParams,
    noise: SensorNoise,
    rng: Xoshiro256PlusPlus,
    deflection_offset: [f64; 4],
    seat_deflection_offset: f64,
    hub_offset: [f64; 4],
    body_accel_bias: f64,
    gyro_bias: [f64; 2],
    faults: FaultPlan,
    last_time: Option<f64>,
    last: Sensed,
}

fn uniform(rng: &mut Xoshiro256PlusPlus, half_width: f64) -> f64 {
    let u: f64 = rand_distr::Uniform::new_inclusive(-1.0, 1.0)
        .map(|d| d.sample(rng))
        .unwrap_or(0.0);
    u * half_width
}

impl SensorModel {
    /// Sensors drawn from `params` (offsets and initial biases now, from the seed).
    pub fn new(params: &SensorParams, noise: SensorNoise, faults: FaultPlan) -> Self {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(params.seed);
        let deflection_offset =
            std::array::from_fn(|_| uniform(&mut rng, params.ride_height_offset));
        let seat_deflection_offset = uniform(&mut rng, params.ride_height_offset);
        let hub_offset = std::array::from_fn(|_| uniform(&mut rng, params.hub_accel_offset));
        let gyro_bias = std::array::from_fn(|_| uniform(&mut rng, params.gyro_initial_bias));
        SensorModel {
            params: params.clone(),
            noise,
            rng,
            deflection_offset,
            seat_deflection_offset,
            hub_offset,
            body_accel_bias: 0.0,
            gyro_bias,
            faults,
            last_time: None,
            last: Sensed::default(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    /// The fault plan.
    pub fn faults(&self) -> &FaultPlan {
        &self.faults
    }

    fn gauss(&mut self, sigma: f64) -> f64 {
        let z: f64 = StandardNormal.sample(&mut self.rng);
        sigma * z
    }

    /// The sensors' clock starts again: the last reading counts as taken at `time`.
    pub fn restart_clock(&mut self, time: f64) {
        self.last_time = Some(time);
    }

    /// What the sensors read at simulated time `time` when the car's true quantities are
    /// `ideal`. A second call at the same time returns the same reading.
    pub fn read(&mut self, ideal: &Sensed, time: f64) -> Sensed {
        if self.last_time == Some(time) {
            return self.last;
        }
        let elapsed = self.last_time.map_or(0.0, |t| (time - t).max(0.0));
        let mut reading = *ideal;
        if self.noise == SensorNoise::On {
            let p = self.params.clone();
            let walk = elapsed.sqrt();
            self.body_accel_bias += self.gauss(p.body_accel_bias_walk * walk);
            for i in 0..2 {
                self.gyro_bias[i] += self.gauss(p.gyro_bias_walk * walk);
            }
            for i in 0..4 {
                reading.deflection[i] +=
                    self.deflection_offset[i] + self.gauss(p.ride_height_noise);
            }
            for i in 0..4 {
                reading.hub_accel[i] += self.hub_offset[i] + self.gauss(p.hub_accel_noise);
            }
            reading.body_accel += self.body_accel_bias + self.gauss(p.body_accel_noise);
            reading.pitch_rate += self.gyro_bias[0] + self.gauss(p.gyro_noise);
            reading.roll_rate += self.gyro_bias[1] + self.gauss(p.gyro_noise);
            reading.seat_accel += self.gauss(p.seat_accel_noise);
            reading.seat_deflection +=
                self.seat_deflection_offset + self.gauss(p.ride_height_noise);
        }
        let previous = self.last;
        let params = &self.params;
        self.faults
            .apply(&mut reading, &previous, time, |s| params.sigma(s));
        self.last_time = Some(time);
        self.last = reading;
        reading
    }

    /// Which SENSOR frames go out at `time` (a `missing` fault withholds its sensor's frame),
    /// in the group's order: ride height, hub accelerations, body motion, seat.
    pub fn frames_present(&self, time: f64) -> [bool; 4] {
        self.faults.frames_present(time)
    }
}
