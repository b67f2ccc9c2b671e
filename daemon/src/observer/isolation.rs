//! Which sensor broke the kinematic relations ([`super::parity`]): each residual less its
//! slow mean, over its own spread, is a point in five dimensions; each suspect moves it along
//! its own direction, and the suspect whose direction explains the most (the largest squared
//! projection, a one-fault likelihood ratio) is named once that projection has stood above
//! the threshold for a run of cycles, explaining most of the point's distance from the
//! origin ([`EXPLAINED`]): errors at two corners at once (a bump's edge under both wheels of
//! an axle or a side, sampled too coarsely) lie between the directions, not along one. The
//! means and spreads are learnt from the car's own
//! residuals (a running average at first, then a slow one), and stand still while a suspect
//! is over the threshold, so a fault stays visible for as long as it lasts.

use super::parity::{Residuals, NR};

/// The share of the squared distance a suspect's projection must explain: one fault moves
/// the residuals along its direction, noise adds about one spread squared per residual.
pub const EXPLAINED: f64 = 0.8;

/// What moves the residuals in one direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Suspect {
    /// A corner's ride height or hub accelerometer (FL, FR, RL, RR).
    Corner(usize),
    /// The seat accelerometer or the seat deflection sensor.
    Seat,
    /// The body's vertical accelerometer.
    BodyAccel,
    /// The pitch rate gyro.
    PitchRate,
    /// The roll rate gyro.
    RollRate,
}

/// The suspects, in the order of their directions.
pub const SUSPECTS: [Suspect; 8] = [
    Suspect::Corner(0),
    Suspect::Corner(1),
    Suspect::Corner(2),
    Suspect::Corner(3),
    Suspect::Seat,
    Suspect::BodyAccel,
    Suspect::PitchRate,
    Suspect::RollRate,
];

/// The settings of the test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsolationSettings {
    /// The projection, in spreads, a suspect must pass.
    pub threshold: f64,
    /// Cycles in a row it must stay over it, the same suspect first.
    pub persistence: u32,
    /// s: the time constant of the slow mean (accelerometer offsets, biases).
    pub mean_time: f64,
    /// s: the time constant of the spread.
    pub spread_time: f64,
    /// m: the least spread of each residual (the ride heights' noise alone).
    pub spread_floor: [f64; NR],
    /// How many times its usual square the sampling error must pass to widen the spread.
    pub sampling_over_usual: f64,
}

/// The test's state.
#[derive(Debug, Clone)]
pub struct ParityIsolation {
    settings: IsolationSettings,
    dt: f64,
    /// Each suspect's direction in the residuals (before scaling by the spreads).
    directions: [[f64; NR]; 8],
    mean: [f64; NR],
    variance: [f64; NR],
    /// The slow mean of each residual's squared sampling error, which its learnt variance
    /// already holds.
    usual_sampling: [f64; NR],
    samples: u64,
    run: u32,
    leading: Option<usize>,
    projections: [f64; 8],
    peak: f64,
}

impl ParityIsolation {
    /// For corners at `corners` (x forward, y left of the CG, m) and the seat at `seat`, at
    /// control period `dt`.
    pub fn new(
        settings: IsolationSettings,
        corners: [(f64, f64); 4],
        seat: (f64, f64),
        dt: f64,
    ) -> Self {
        let mut directions = [[0.0; NR]; 8];
        for (c, d) in directions.iter_mut().take(NR).enumerate() {
            d[c] = 1.0;
        }
        // The signs of each term in the residuals (see `parity`): the body's acceleration
        // enters every corner against the seat; the angles by each lever.
        directions[5] = [-1.0, -1.0, -1.0, -1.0, 1.0];
        directions[6] = std::array::from_fn(|j| if j < 4 { corners[j].0 } else { -seat.0 });
        directions[7] = std::array::from_fn(|j| if j < 4 { -corners[j].1 } else { seat.1 });
        ParityIsolation {
            settings,
            dt,
            directions,
            mean: [0.0; NR],
            variance: [0.0; NR],
            usual_sampling: [0.0; NR],
            samples: 0,
            run: 0,
            leading: None,
            projections: [0.0; 8],
            peak: 0.0,
        }
    }

    /// Forgets the means, spreads and run (a gap, a reset).
    pub fn reset(&mut self) {
        self.mean = [0.0; NR];
        self.variance = [0.0; NR];
        self.usual_sampling = [0.0; NR];
        self.samples = 0;
        self.run = 0;
        self.leading = None;
        self.projections = [0.0; 8];
    }

    /// The largest projection since start, in spreads (once the spreads are learnt; over
    /// the share [`EXPLAINED`] or not).
    pub fn peak(&self) -> f64 {
        self.peak.sqrt()
    }

    /// Each suspect's squared projection of the last residuals, in spreads squared.
    pub fn projections(&self) -> &[f64; 8] {
        &self.projections
    }

    /// The squared projection of `suspect`.
    pub fn projection(&self, suspect: Suspect) -> f64 {
        SUSPECTS
            .iter()
            .position(|s| *s == suspect)
            .map_or(0.0, |h| self.projections[h])
    }

    /// Residuals less their slow means.
    pub fn centred(&self, r: &Residuals) -> Residuals {
        std::array::from_fn(|j| r[j] - self.mean[j])
    }

    fn spread(&self, j: usize) -> f64 {
        self.variance[j].sqrt().max(self.settings.spread_floor[j])
    }

    /// One cycle's residuals and their sampling errors (what exceeds their usual level widens
    /// the spreads); the suspect named, if this cycle completes its run.
    pub fn observe(&mut self, r: &Residuals, sampling_error: &Residuals) -> Option<Suspect> {
        // Only the sampling error beyond its usual level (by the settings' factor) widens the
        // spread: the rest is in the learnt variance already.
        let spread: [f64; NR] = std::array::from_fn(|j| {
            let excess = sampling_error[j] * sampling_error[j]
                - self.settings.sampling_over_usual * self.usual_sampling[j];
            self.spread(j).hypot(excess.max(0.0).sqrt())
        });
        let z: [f64; NR] = std::array::from_fn(|j| (r[j] - self.mean[j]) / spread[j]);
        for (h, d) in self.directions.iter().enumerate() {
            let u: [f64; NR] = std::array::from_fn(|j| d[j] / spread[j]);
            let norm2: f64 = u.iter().map(|x| x * x).sum();
            let dot: f64 = (0..NR).map(|j| u[j] * z[j]).sum();
            self.projections[h] = if norm2 > 0.0 { dot * dot / norm2 } else { 0.0 };
        }
        let (best, largest) = self
            .projections
            .iter()
            .enumerate()
            .fold((0, 0.0), |a, (h, p)| if *p > a.1 { (h, *p) } else { a });
        let threshold2 = self.settings.threshold * self.settings.threshold;
        let distance2: f64 = z.iter().map(|v| v * v).sum();
        // The first samples only learn: the spread is not yet known.
        let learning = self.samples < (self.settings.spread_time / self.dt) as u64 / 10;
        if !learning && largest < EXPLAINED * distance2 {
            // What counts against the threshold is a projection that explains the point.
        } else if !learning {
            self.peak = self.peak.max(largest);
        }
        if largest > threshold2 && !learning {
            if largest < EXPLAINED * distance2 {
                // Over the threshold but along no one suspect: the means and spreads stand
                // still, and no suspect's run goes on.
                self.run = 0;
                self.leading = None;
                return None;
            }
            self.run = if self.leading == Some(best) {
                self.run.saturating_add(1)
            } else {
                1
            };
            self.leading = Some(best);
            return (self.run == self.settings.persistence).then_some(SUSPECTS[best]);
        }
        self.run = 0;
        self.leading = None;
        self.samples = self.samples.saturating_add(1);
        let n = self.samples as f64;
        let mean_gain = (1.0 / n).max(self.dt / self.settings.mean_time);
        let spread_gain = (1.0 / n).max(self.dt / self.settings.spread_time);
        for j in 0..NR {
            let d = r[j] - self.mean[j];
            self.mean[j] += mean_gain * d;
            self.variance[j] += spread_gain * (d * d - self.variance[j]);
            let e2 = sampling_error[j] * sampling_error[j];
            self.usual_sampling[j] += spread_gain * (e2 - self.usual_sampling[j]);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> IsolationSettings {
        IsolationSettings {
            threshold: 7.0,
            persistence: 5,
            mean_time: 2.0,
            spread_time: 10.0,
            spread_floor: [1e-4; NR],
            sampling_over_usual: 1.0,
        }
    }

    fn isolation() -> ParityIsolation {
        isolation_with(settings())
    }

    fn isolation_with(settings: IsolationSettings) -> ParityIsolation {
        let corners = [(1.2, 0.75), (1.2, -0.75), (-1.4, 0.75), (-1.4, -0.75)];
        ParityIsolation::new(settings, corners, (0.3, 0.25), 0.002)
    }

    /// Deterministic noise of unit spread, about.
    fn noise(k: u64, j: usize) -> f64 {
        let x = ((k * 5 + j as u64) as f64 * 0.618_034).fract();
        (x - 0.5) * 3.46
    }

    fn learnt(p: &mut ParityIsolation, sigma: f64) -> u64 {
        for k in 0..2000 {
            let r = std::array::from_fn(|j| 0.001 + sigma * noise(k, j));
            assert_eq!(p.observe(&r, &[0.0; NR]), None, "cycle {k}");
        }
        2000
    }

    #[test]
    fn each_suspect_is_named_along_its_own_direction_after_its_run() {
        let sigma = 3e-4;
        for (h, suspect) in SUSPECTS.iter().enumerate() {
            let mut p = isolation();
            let start = learnt(&mut p, sigma);
            let d = p.directions[h];
            let norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
            let mut named = Vec::new();
            for k in start..start + 10 {
                // 12 spreads along the suspect's direction, on the learnt offset.
                let r = std::array::from_fn(|j| {
                    0.001 + sigma * noise(k, j) + 12.0 * sigma * d[j] / norm
                });
                if let Some(s) = p.observe(&r, &[0.0; NR]) {
                    named.push((k - start, s));
                }
            }
            assert_eq!(named, vec![(4, *suspect)], "{suspect:?}");
        }
    }

    #[test]
    fn errors_at_two_corners_at_once_name_no_one() {
        let sigma = 3e-4;
        let mut p = isolation();
        let start = learnt(&mut p, sigma);
        for k in start..start + 20 {
            // Both front corners 12 spreads off: nearest the pitch gyro's direction, but
            // half the distance unexplained.
            let r = std::array::from_fn(|j| {
                0.001 + sigma * noise(k, j) + if j < 2 { 12.0 * sigma } else { 0.0 }
            });
            assert_eq!(p.observe(&r, &[0.0; NR]), None, "cycle {k}");
        }
    }

    #[test]
    fn only_a_sampling_error_beyond_its_usual_level_holds_a_suspect_back() {
        let sigma = 3e-4;
        let usual = [2.0 * sigma; NR];
        let mut p = isolation();
        for k in 0..2000 {
            let r = std::array::from_fn(|j| 0.001 + sigma * noise(k, j));
            assert_eq!(p.observe(&r, &usual), None, "cycle {k}");
        }
        // 9 spreads at the rear-left corner: named with the usual sampling error (in the
        // learnt spread already), not while that error is five times its usual level.
        let off = |k: u64| -> Residuals {
            std::array::from_fn(|j| {
                0.001 + sigma * noise(k, j) + if j == 2 { 9.0 * sigma } else { 0.0 }
            })
        };
        let spiking = (2000..2010).find_map(|k| p.observe(&off(k), &usual.map(|e| 5.0 * e)));
        assert_eq!(spiking, None);
        let usual_level = (2010..2020).find_map(|k| p.observe(&off(k), &usual));
        assert_eq!(usual_level, Some(Suspect::Corner(2)));
    }

    #[test]
    fn a_sampling_error_under_the_factor_over_its_usual_level_holds_no_suspect_back() {
        // A sampling error a little over its usual level, as a hub reading more than it felt
        // raises its own: 1.2 times here, 1.44 times its square.
        let sigma = 3e-4;
        let usual = [2.0 * sigma; NR];
        let named = |factor: f64| {
            let mut p = isolation_with(IsolationSettings {
                sampling_over_usual: factor,
                ..settings()
            });
            for k in 0..2000 {
                let r = std::array::from_fn(|j| 0.001 + sigma * noise(k, j));
                assert_eq!(p.observe(&r, &usual), None, "cycle {k}");
            }
            (2000..2010).find_map(|k| {
                let r = std::array::from_fn(|j| {
                    0.001 + sigma * noise(k, j) + if j == 2 { 9.0 * sigma } else { 0.0 }
                });
                p.observe(&r, &usual.map(|e| 1.2 * e))
            })
        };
        assert_eq!(named(1.0), None);
        assert_eq!(named(1.5), Some(Suspect::Corner(2)));
    }

    #[test]
    fn a_constant_offset_is_learnt_and_noise_names_no_one() {
        let mut p = isolation();
        learnt(&mut p, 3e-4);
        for j in 0..NR {
            assert!((p.mean[j] - 0.001).abs() < 3e-5, "{:?}", p.mean);
            assert!(
                (p.spread(j) / 3e-4 - 1.0).abs() < 0.1,
                "{j}: {}",
                p.spread(j)
            );
        }
    }
}
