//! A sensor's innovation spread learnt from its own innovations, for the χ² test of a sensor
//! whose innovations the model's variance overstates by far: the seat accelerometer. The
//! filter allows the seat an unmodelled force as large as a corner's, which keeps its
//! estimate robust, but the seat's forces (its spring, damper and actuator) are all in the
//! model, so its innovations stay near the sensor's own noise on every road, under a
//! hundredth of the σ the model gives them, and a test on the model's σ cannot see a fault.
//! A running mean square at first, then a slow one; it learns only while the sensor is used
//! and its test is under its threshold, so a fault does not teach it, and it never falls
//! below the sensor's own noise.

/// The learnt mean square of one sensor's innovations.
#[derive(Debug, Clone)]
pub struct LearntSpread {
    mean_square: f64,
    samples: u64,
    /// Cycles of the slow mean's time constant.
    time_cycles: f64,
    floor: f64,
}

impl LearntSpread {
    /// A spread learnt with time constant `time` (s) at period `dt` (s), never below the
    /// variance `floor`.
    pub fn new(time: f64, dt: f64, floor: f64) -> Self {
        LearntSpread {
            mean_square: 0.0,
            samples: 0,
            time_cycles: (time / dt).max(1.0),
            floor,
        }
    }

    /// One innovation of a cycle the sensor is used and healthy.
    pub fn observe(&mut self, innovation: f64) {
        let square = innovation * innovation;
        if !square.is_finite() {
            return;
        }
        self.samples += 1;
        let weight = (1.0 / self.samples as f64).max(1.0 / self.time_cycles);
        self.mean_square += weight * (square - self.mean_square);
    }

    /// The variance to normalise the innovations by.
    pub fn variance(&self) -> f64 {
        self.mean_square.max(self.floor)
    }

    /// Forgets what it learnt (the filter starts again).
    pub fn reset(&mut self) {
        self.mean_square = 0.0;
        self.samples = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_learns_the_mean_square_and_keeps_the_floor() {
        let mut s = LearntSpread::new(10.0, 0.002, 1e-4);
        assert_eq!(s.variance(), 1e-4);
        for k in 0..20_000 {
            s.observe(if k % 2 == 0 { 0.03 } else { -0.03 });
        }
        assert!((s.variance() - 9e-4).abs() < 1e-12, "{}", s.variance());
        let mut quiet = LearntSpread::new(10.0, 0.002, 1e-4);
        for _ in 0..1000 {
            quiet.observe(0.001);
        }
        assert_eq!(quiet.variance(), 1e-4);
    }

    #[test]
    fn a_step_moves_the_slow_mean_by_a_cycle_s_share_and_nan_is_not_learnt() {
        let mut s = LearntSpread::new(1.0, 0.01, 0.0);
        for _ in 0..1000 {
            s.observe(0.1);
        }
        s.observe(f64::NAN);
        assert!((s.variance() - 0.01).abs() < 1e-12);
        s.observe(1.0);
        // 100 cycles' time constant: one cycle of 1.0 moves it by a hundredth of 0.99.
        assert!(
            (s.variance() - (0.01 + 0.0099)).abs() < 1e-12,
            "{}",
            s.variance()
        );
        s.reset();
        assert_eq!(s.variance(), 0.0);
    }
}
