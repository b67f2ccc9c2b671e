//! ISO 8608 random roads by harmonic superposition.
//!
//! Displacement PSD Gd(n) = Gd(n0) (n/n0)^-2 with n0 = 0.1 cycles/m and the class's
//! geometric-mean Gd(n0) (A: 16e-6 m³ ... H: 262144e-6 m³). Each track is a sum of cosines
//! at n_k = k/L with amplitudes sqrt(2 Gd(n_k) Δn) and seeded random phases over
//! 0.01..4 cycles/m, evaluated on a 2 cm grid by one inverse FFT, then interpolated. Left and
//! right tracks are independent. The first 5 m are faded in so the car starts at rest.

use std::sync::Arc;

use rustfft::{num_complex::Complex, FftPlanner};

use super::{Drive, Road, RoadError};

/// Spatial frequency of the class reference, cycles/m.
pub const N0: f64 = 0.1;
/// Band synthesised, cycles/m.
pub const BAND: (f64, f64) = (0.01, 4.0);
/// Grid spacing, m.
pub const DX: f64 = 0.02;
const FADE_IN: f64 = 5.0;

/// Geometric-mean Gd(n0) of a class, m³.
pub fn class_gd0(class: char) -> Option<f64> {
    let index = "ABCDEFGH".find(class.to_ascii_uppercase())?;
    Some(16e-6 * 4f64.powi(index as i32))
}

/// The class line Gd(n), m³.
pub fn class_psd(class: char, n: f64) -> Option<f64> {
    Some(class_gd0(class)? * (n / N0).powi(-2))
}

/// SplitMix64: small, seeded, and the same on every platform.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// One synthesised track: heights on a uniform grid from x = 0.
#[derive(Debug, Clone)]
pub struct Track {
    heights: Arc<Vec<f64>>,
}

impl Track {
    /// Synthesises a track at least `length` metres long.
    pub fn synthesise(class: char, length: f64, rng: &mut SplitMix64) -> Option<Self> {
        let gd0 = class_gd0(class)?;
        let samples = ((length / DX).ceil() as usize + 2)
            .next_power_of_two()
            .max(1024);
        let span = samples as f64 * DX;
        let dn = 1.0 / span;
        let mut spectrum = vec![Complex::new(0.0, 0.0); samples];
        for (k, bin) in spectrum.iter_mut().enumerate().take(samples / 2).skip(1) {
            let n = k as f64 * dn;
            let phase = 2.0 * std::f64::consts::PI * rng.next_f64();
            if n < BAND.0 || n > BAND.1 {
                continue;
            }
            let amplitude = (2.0 * gd0 * (n / N0).powi(-2) * dn).sqrt();
            *bin = Complex::from_polar(amplitude, phase);
        }
        // z_j = Re sum_k A_k e^{i(2 pi k j / N + phi_k)}: an inverse DFT without scaling.
        FftPlanner::new()
            .plan_fft_inverse(samples)
            .process(&mut spectrum);
        Some(Track {
            heights: Arc::new(spectrum.iter().map(|c| c.re).collect()),
        })
    }

    /// Grid samples.
    pub fn samples(&self) -> &[f64] {
        &self.heights
    }

    /// Height at distance `x` (linear interpolation; 0 before the start, held at the end).
    pub fn at(&self, x: f64) -> f64 {
        if x <= 0.0 {
            return 0.0;
        }
        let pos = x / DX;
        let i = pos.floor() as usize;
        let h = &self.heights;
        if i + 1 >= h.len() {
            return h.last().copied().unwrap_or(0.0);
        }
        let frac = pos - i as f64;
        let fade = if x < FADE_IN {
            0.5 * (1.0 - (std::f64::consts::PI * x / FADE_IN).cos())
        } else {
            1.0
        };
        fade * (h[i] + frac * (h[i + 1] - h[i]))
    }
}

/// A random road driven at constant speed.
#[derive(Debug, Clone)]
pub struct Iso8608Road {
    left: Track,
    right: Track,
    speed: f64,
    wheelbase: f64,
}

impl Iso8608Road {
    /// Synthesises the tracks a drive needs.
    pub fn new(class: char, drive: Drive, wheelbase: f64) -> Result<Self, RoadError> {
        let mut rng = SplitMix64::new(drive.seed);
        let length = drive.speed * drive.duration + wheelbase + 10.0;
        let bad = || RoadError::BadValue {
            profile: format!("iso8608:{class}"),
            what: "class must be A..H".into(),
        };
        let left = Track::synthesise(class, length, &mut rng).ok_or_else(bad)?;
        let right = Track::synthesise(class, length, &mut rng).ok_or_else(bad)?;
        Ok(Iso8608Road {
            left,
            right,
            speed: drive.speed,
            wheelbase,
        })
    }

    /// The left track (for checking its spectrum).
    pub fn left_track(&self) -> &Track {
        &self.left
    }
}

impl Road for Iso8608Road {
    fn heights(&self, t: f64) -> [f64; 4] {
        // The front axle is a wheelbase ahead of the rear one on the same track.
        let rear = self.speed * t;
        let front = rear + self.wheelbase;
        [
            self.left.at(front),
            self.right.at(front),
            self.left.at(rear),
            self.right.at(rear),
        ]
    }
}
