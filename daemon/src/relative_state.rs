//! The lab oracle in the laws' frame. From the sensors the laws' body positions are relative
//! to the road's slow mean: the observer's road model breaks at `road_break` cycles/m at the
//! vehicle's speed, or (`position_high_pass`) they are its rates integrated and high-passed.
//! The STATE group's positions are absolute, which no observer can rebuild (an ISO 8608 road
//! is integrated white noise), so a law fed them regulates what it cannot have on a car.
//! [`RelativeState`] gives the laws the true state with the body's heave, pitch and roll
//! high-passed at the same corner and the wheels and the seat moved with them, every
//! deflection and rate the car's own: what a perfect observer with those settings would give.

use crate::measurement::Measurement;
use crate::observer::rate_positions::{RatePositions, MODES};
use crate::observer::ObserverConfig;
use crate::vehicle::Vehicle;

/// The true state, positions relative to the road's slow mean.
#[derive(Debug, Clone)]
pub struct RelativeState {
    positions: RatePositions,
    /// `position_high_pass`, when set: the corner regardless of speed.
    fixed_hz: Option<f64>,
    road_break: f64,
    fallback_speed: f64,
    last: [f64; 3],
}

impl RelativeState {
    /// At the observer's corner for `config.fallback_speed`, control period `dt`, from rest.
    pub fn new(vehicle: &Vehicle, config: &ObserverConfig, dt: f64) -> Self {
        let fixed_hz = (config.position_high_pass > 0.0).then_some(config.position_high_pass);
        let mut relative = RelativeState {
            positions: RatePositions::new(vehicle, 0.0, dt),
            fixed_hz,
            road_break: config.road_break,
            fallback_speed: config.fallback_speed,
            last: [0.0; 3],
        };
        relative.set_speed(config.fallback_speed);
        relative
    }

    /// The corner, Hz, at `speed` m/s.
    pub fn corner_hz(&self, speed: f64) -> f64 {
        self.fixed_hz.unwrap_or(self.road_break * speed.max(0.0))
    }

    /// The speed assumed without VEHICLE_SPEED frames, m/s.
    pub fn fallback_speed(&self) -> f64 {
        self.fallback_speed
    }

    /// The road's break follows the vehicle's speed.
    pub fn set_speed(&mut self, speed: f64) {
        let corner = self.corner_hz(speed);
        self.positions.set_cutoff(corner);
    }

    /// The true state `m`, `periods` control periods after the last one given, in the laws'
    /// frame.
    pub fn apply(&mut self, m: &Measurement, periods: u32) -> Measurement {
        let mut x = m.state_vector();
        let now = MODES.map(|i| x[i]);
        for _ in 1..periods {
            self.positions.add([0.0; 3]);
        }
        self.positions
            .add(std::array::from_fn(|i| now[i] - self.last[i]));
        self.last = now;
        self.positions.apply(&mut x);
        Measurement::from_state_vector(&x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deflections(vehicle: &Vehicle, m: &Measurement) -> [f64; 5] {
        let x = m.state_vector();
        let dot = |g: [f64; 8]| (0..8).map(|j| g[j] * x[j]).sum::<f64>();
        let mut d: [f64; 5] = std::array::from_fn(|c| {
            if c < 4 {
                dot(crate::design_model::corner_gradient(vehicle, c))
            } else {
                0.0
            }
        });
        d[4] = dot(crate::design_model::seat_gradient(vehicle));
        d
    }

    #[test]
    fn a_held_offset_decays_at_the_road_break_and_deflections_and_rates_stay_true() {
        let vehicle = Vehicle::default();
        let config = ObserverConfig {
            position_high_pass: 0.0,
            ..ObserverConfig::default()
        };
        let dt = 0.002;
        let mut relative = RelativeState::new(&vehicle, &config, dt);
        let corner = config.road_break * config.fallback_speed;
        assert_eq!(relative.corner_hz(config.fallback_speed), corner);
        // The body rises 2 cm in one period and stays there: a first-order high-pass of a
        // step, e^(-2π f t) after t.
        let mut m = Measurement {
            heave: 0.02,
            pitch: -0.003,
            roll: 0.004,
            seat: 0.021,
            wheel: [0.01, 0.011, 0.012, 0.013],
            heave_rate: 0.1,
            pitch_rate: 0.02,
            roll_rate: -0.03,
            seat_rate: 0.2,
            wheel_rate: [0.3, 0.4, 0.5, 0.6],
        };
        let first = relative.apply(&m, 1);
        assert!(
            (first.heave - 0.02).abs() < 0.02 * 2.0 * std::f64::consts::PI * corner * dt * 1.01
        );
        for (a, b) in deflections(&vehicle, &first)
            .iter()
            .zip(deflections(&vehicle, &m))
        {
            assert!((a - b).abs() < 1e-12);
        }
        let seconds = 5.0;
        let steps = (seconds / dt) as u32;
        let mut later = first;
        for _ in 1..steps {
            later = relative.apply(&m, 1);
        }
        let expected = 0.02 * (-2.0 * std::f64::consts::PI * corner * seconds).exp();
        assert!(
            (later.heave - expected).abs() < 0.01 * expected,
            "{} against {expected}",
            later.heave
        );
        for (a, b) in deflections(&vehicle, &later)
            .iter()
            .zip(deflections(&vehicle, &m))
        {
            assert!((a - b).abs() < 1e-12);
        }
        assert_eq!(later.state_vector()[8..], m.state_vector()[8..]);
        // A set missed: the positions decay through it and the increment is taken whole.
        m.heave = 0.03;
        let gap = relative.apply(&m, 3);
        assert!(gap.heave > later.heave + 0.009 && gap.heave < later.heave + 0.01);
    }

    #[test]
    fn the_corner_follows_the_speed_unless_position_high_pass_fixes_it() {
        let vehicle = Vehicle::default();
        let config = ObserverConfig {
            position_high_pass: 0.0,
            ..ObserverConfig::default()
        };
        let relative = RelativeState::new(&vehicle, &config, 0.002);
        assert_eq!(relative.corner_hz(30.0), config.road_break * 30.0);
        let fixed = ObserverConfig {
            position_high_pass: 0.2,
            ..ObserverConfig::default()
        };
        let relative = RelativeState::new(&vehicle, &fixed, 0.002);
        assert_eq!(relative.corner_hz(30.0), 0.2);
        assert_eq!(relative.corner_hz(10.0), 0.2);
    }
}
