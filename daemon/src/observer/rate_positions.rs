//! The body's heave, pitch and roll positions as the integral of the filter's rates, high
//! passed. The filter's rates follow the car closely (a few per cent of the passive car's
//! RMS), while its own positions of these three whole-body modes rest on the road model's
//! slow mean and miss much of a single-wheel bump. Every deflection the filter estimates is
//! kept: the wheels and the seat move with the body's correction.

use crate::design_model::{corner_gradient, seat_gradient};
use crate::vehicle::Vehicle;

/// Heave, pitch, roll: the 16-state vector's indices of their positions; rates follow 8 later.
pub const MODES: [usize; 3] = [5, 6, 7];
const RATE_OFFSET: usize = 8;
const SEAT: usize = 4;

/// The integrated and high-passed body positions.
#[derive(Debug, Clone)]
pub struct RatePositions {
    /// Per step of one control period: how much of the last position is kept.
    keep: f64,
    dt: f64,
    positions: [f64; 3],
    /// How each corner's wheel and the seat move with the body's heave, pitch and roll: the
    /// body's part of their deflection gradients, so those deflections stay as they are.
    followers: [(usize, [f64; 3]); 5],
}

impl RatePositions {
    /// High-pass corner `cutoff_hz` (0: none, the filter's positions stand) at control period `dt`.
    pub fn new(vehicle: &Vehicle, cutoff_hz: f64, dt: f64) -> Self {
        RatePositions {
            keep: keep_per_step(cutoff_hz, dt),
            dt,
            positions: [0.0; 3],
            followers: std::array::from_fn(|i| {
                // A deflection is the body's part minus (corners) or plus (the seat) the
                // follower's own coordinate, whose gradient entry is -1 or +1.
                let (state, g) = match i {
                    4 => (SEAT, seat_gradient(vehicle)),
                    corner => (corner, corner_gradient(vehicle, corner)),
                };
                let own = g[state];
                (state, MODES.map(|m| -g[m] / own))
            }),
        }
    }

    /// A new corner, the positions integrated so far kept.
    pub fn set_cutoff(&mut self, cutoff_hz: f64) {
        self.keep = keep_per_step(cutoff_hz, self.dt);
    }

    /// Whether the filter's own positions are replaced.
    pub fn active(&self) -> bool {
        self.keep > 0.0
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.positions = [0.0; 3];
    }

    /// `periods` control periods at the estimated state `x`'s rates.
    pub fn advance(&mut self, x: &[f64; 16], periods: u32) {
        let step = MODES.map(|m| x[m + RATE_OFFSET] * self.dt);
        for _ in 0..periods {
            self.add(step);
        }
    }

    /// One period in which heave, pitch and roll moved by `increments`.
    pub fn add(&mut self, increments: [f64; 3]) {
        for (p, d) in self.positions.iter_mut().zip(increments) {
            *p = self.keep * (*p + d);
        }
    }

    /// `x` with the body's three positions replaced and the wheels and seat moved with them.
    pub fn apply(&self, x: &mut [f64; 16]) {
        if !self.active() {
            return;
        }
        let d: [f64; 3] = std::array::from_fn(|i| self.positions[i] - x[MODES[i]]);
        for (state, body) in &self.followers {
            x[*state] += (0..3).map(|i| body[i] * d[i]).sum::<f64>();
        }
        for (i, &m) in MODES.iter().enumerate() {
            x[m] = self.positions[i];
        }
    }
}

/// The first-order high-pass's share of the last position kept each step; 0 for no filter.
fn keep_per_step(cutoff_hz: f64, dt: f64) -> f64 {
    if cutoff_hz > 0.0 {
        1.0 / (1.0 + 2.0 * std::f64::consts::PI * cutoff_hz * dt)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deflections(vehicle: &Vehicle, x: &[f64; 16]) -> [f64; 5] {
        let dot = |g: [f64; 8]| (0..8).map(|j| g[j] * x[j]).sum::<f64>();
        let mut d = [0.0; 5];
        for (corner, d) in d.iter_mut().take(4).enumerate() {
            *d = dot(corner_gradient(vehicle, corner));
        }
        d[4] = dot(seat_gradient(vehicle));
        d
    }

    #[test]
    fn the_body_takes_the_integrated_rates_and_every_deflection_stays() {
        let vehicle = Vehicle::default();
        let dt = 0.002;
        let mut positions = RatePositions::new(&vehicle, 0.2, dt);
        let mut x: [f64; 16] = std::array::from_fn(|i| 0.01 * (i as f64 + 1.0));
        // Heave rate 0.1 m/s, pitch rate -0.02 rad/s, roll rate 0.03 rad/s for 100 ms.
        x[13] = 0.1;
        x[14] = -0.02;
        x[15] = 0.03;
        positions.advance(&x, 50);
        let before = deflections(&vehicle, &x);
        let mut corrected = x;
        positions.apply(&mut corrected);
        let keep = 1.0 / (1.0 + 2.0 * std::f64::consts::PI * 0.2 * dt);
        // The discrete leaky integral of a constant rate r over n steps.
        let integral = |r: f64| r * dt * (1..=50).map(|k| keep.powi(k)).sum::<f64>();
        for (m, r) in [(5, 0.1), (6, -0.02), (7, 0.03)] {
            assert!((corrected[m] - integral(r)).abs() < 1e-12, "state {m}");
        }
        let after = deflections(&vehicle, &corrected);
        for (b, a) in before.iter().zip(&after) {
            assert!((a - b).abs() < 1e-12, "{before:?} {after:?}");
        }
        // Velocities are the filter's own.
        assert_eq!(corrected[8..], x[8..]);
    }

    #[test]
    fn at_rest_the_positions_decay_and_zero_leaves_the_filter_s_own() {
        let vehicle = Vehicle::default();
        let mut positions = RatePositions::new(&vehicle, 0.2, 0.002);
        let mut x = [0.0; 16];
        x[13] = 0.1;
        positions.advance(&x, 100);
        x[13] = 0.0;
        let mut y = x;
        positions.apply(&mut y);
        let moved = y[5];
        positions.advance(&x, 5000);
        let mut z = x;
        positions.apply(&mut z);
        assert!(
            moved > 0.01 && z[5].abs() < 1e-3 * moved,
            "{moved} then {}",
            z[5]
        );

        let off = RatePositions::new(&vehicle, 0.0, 0.002);
        let mut w: [f64; 16] = std::array::from_fn(|i| i as f64);
        let before = w;
        off.apply(&mut w);
        assert_eq!(w, before);
    }
}
