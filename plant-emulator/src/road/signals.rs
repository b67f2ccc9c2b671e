//! Deterministic test inputs: sine, sweep and step, the same on both tracks.

use super::TrackPair;
use std::f64::consts::PI;

/// z = A sin(2π f t).
#[derive(Debug, Clone, Copy)]
pub struct Sine {
    /// Hz.
    pub hz: f64,
    /// m.
    pub amplitude: f64,
}

impl TrackPair for Sine {
    fn at(&self, t: f64) -> (f64, f64) {
        let z = if t > 0.0 {
            self.amplitude * (2.0 * PI * self.hz * t).sin()
        } else {
            0.0
        };
        (z, z)
    }
}

/// z = A sin(2π (f0 t + (f1 − f0) t² / 2T)) for 0 ≤ t ≤ T.
#[derive(Debug, Clone, Copy)]
pub struct Sweep {
    /// Hz at t = 0.
    pub from_hz: f64,
    /// Hz at t = duration.
    pub to_hz: f64,
    /// m.
    pub amplitude: f64,
    /// s.
    pub duration: f64,
}

impl TrackPair for Sweep {
    fn at(&self, t: f64) -> (f64, f64) {
        if t <= 0.0 || t > self.duration {
            return (0.0, 0.0);
        }
        let phase = self.from_hz * t + (self.to_hz - self.from_hz) * t * t / (2.0 * self.duration);
        let z = self.amplitude * (2.0 * PI * phase).sin();
        (z, z)
    }
}

/// z = H for t ≥ t0.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    /// m.
    pub height: f64,
    /// s.
    pub at: f64,
}

impl TrackPair for Step {
    fn at(&self, t: f64) -> (f64, f64) {
        let z = if t >= self.at { self.height } else { 0.0 };
        (z, z)
    }
}
