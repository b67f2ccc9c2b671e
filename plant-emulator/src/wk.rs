//! ISO 2631-1 frequency weighting Wk (vertical, seated), as four analogue sections
//! discretised by the bilinear transform at the plant rate.
//!
//! High-pass s²/(s² + √2ω1 s + ω1²), low-pass 1/(s²/ω2² + √2 s/ω2 + 1), transition
//! (1 + s/ω3)/(s²/ω4² + s/(Q4 ω4) + 1), upward step (ω5/ω6)² (s²/ω5² + s/(Q5 ω5) + 1) /
//! (s²/ω6² + s/(Q6 ω6) + 1), with f1 = 0.4, f2 = 100, f3 = f4 = 12.5, Q4 = 0.63, f5 = 2.37,
//! Q5 = 0.91, f6 = 3.35, Q6 = 0.91 Hz.

use std::f64::consts::{PI, SQRT_2};

/// A discrete second-order section, direct form II transposed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 3],
    z: [f64; 2],
}

impl Biquad {
    /// Bilinear transform of (n0 + n1 s + n2 s²)/(d0 + d1 s + d2 s²) at sample rate `fs`.
    pub fn bilinear(num: [f64; 3], den: [f64; 3], fs: f64) -> Self {
        let k = 2.0 * fs;
        let map = |c: [f64; 3]| {
            [
                c[0] + c[1] * k + c[2] * k * k,
                2.0 * c[0] - 2.0 * c[2] * k * k,
                c[0] - c[1] * k + c[2] * k * k,
            ]
        };
        let (b, a) = (map(num), map(den));
        Biquad {
            b: [b[0] / a[0], b[1] / a[0], b[2] / a[0]],
            a: [1.0, a[1] / a[0], a[2] / a[0]],
            z: [0.0; 2],
        }
    }

    /// Filters one sample.
    pub fn process(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.z[0];
        self.z[0] = self.b[1] * x - self.a[1] * y + self.z[1];
        self.z[1] = self.b[2] * x - self.a[2] * y;
        y
    }

    /// |H(e^{jωT})| at frequency `f` Hz for sample rate `fs`.
    pub fn magnitude(&self, f: f64, fs: f64) -> f64 {
        let w = 2.0 * PI * f / fs;
        let (c1, s1, c2, s2) = (w.cos(), w.sin(), (2.0 * w).cos(), (2.0 * w).sin());
        let num = (
            self.b[0] + self.b[1] * c1 + self.b[2] * c2,
            -(self.b[1] * s1 + self.b[2] * s2),
        );
        let den = (
            self.a[0] + self.a[1] * c1 + self.a[2] * c2,
            -(self.a[1] * s1 + self.a[2] * s2),
        );
        (num.0.hypot(num.1)) / (den.0.hypot(den.1))
    }
}

/// The Wk weighting filter.
#[derive(Debug, Clone, PartialEq)]
pub struct WkFilter {
    sections: [Biquad; 4],
    fs: f64,
}

impl WkFilter {
    /// Wk at sample rate `fs` Hz.
    pub fn new(fs: f64) -> Self {
        let w = |f: f64| 2.0 * PI * f;
        let (w1, w2, w3, w4, w5, w6) = (w(0.4), w(100.0), w(12.5), w(12.5), w(2.37), w(3.35));
        let (q4, q5, q6) = (0.63, 0.91, 0.91);
        let high_pass = Biquad::bilinear([0.0, 0.0, 1.0], [w1 * w1, SQRT_2 * w1, 1.0], fs);
        let low_pass = Biquad::bilinear([1.0, 0.0, 0.0], [1.0, SQRT_2 / w2, 1.0 / (w2 * w2)], fs);
        let transition = Biquad::bilinear(
            [1.0, 1.0 / w3, 0.0],
            [1.0, 1.0 / (q4 * w4), 1.0 / (w4 * w4)],
            fs,
        );
        let gain = (w5 / w6).powi(2);
        let step = Biquad::bilinear(
            [gain, gain / (q5 * w5), gain / (w5 * w5)],
            [1.0, 1.0 / (q6 * w6), 1.0 / (w6 * w6)],
            fs,
        );
        WkFilter {
            sections: [high_pass, low_pass, transition, step],
            fs,
        }
    }

    /// Filters one acceleration sample.
    pub fn process(&mut self, x: f64) -> f64 {
        self.sections.iter_mut().fold(x, |v, s| s.process(v))
    }

    /// |Wk| of the discrete filter at `f` Hz.
    pub fn magnitude(&self, f: f64) -> f64 {
        self.sections
            .iter()
            .map(|s| s.magnitude(f, self.fs))
            .product()
    }
}
