//! Frozen readings: a sensor whose reading stays exactly the same for a run of cycles while
//! the filter's prediction of it moves is stuck. A healthy sensor's own noise (σ at least
//! its DBC resolution) changes its reading from one set to the next about six times in
//! seven, so a run of the same value is already unlikely; requiring the predicted reading
//! to move too keeps a car at rest read by ideal sensors (`--sensor-noise off`) from being
//! called stuck.

use super::model::NY;

/// The runs of unchanged readings of every sensor.
#[derive(Debug, Clone)]
pub struct FrozenReadings {
    cycles: u32,
    motion: [f64; NY],
    last: Option<[f64; NY]>,
    run: [u32; NY],
    low: [f64; NY],
    high: [f64; NY],
}

impl FrozenReadings {
    /// A sensor is frozen after `cycles` readings equal to the one before (0: never) while
    /// its predicted reading spans more than `motion[i]`.
    pub fn new(cycles: u32, motion: [f64; NY]) -> Self {
        FrozenReadings {
            cycles,
            motion,
            last: None,
            run: [0; NY],
            low: [0.0; NY],
            high: [0.0; NY],
        }
    }

    /// Forgets every run (a gap, a reset): the next reading starts afresh.
    pub fn restart(&mut self) {
        self.last = None;
        self.run = [0; NY];
    }

    /// Whether sensor `i`'s current run is frozen.
    pub fn is_frozen(&self, i: usize) -> bool {
        self.cycles > 0 && self.run[i] >= self.cycles && self.moved(i)
    }

    /// Whether sensor `i` is half way to frozen: the other tests wait for it, since a stuck
    /// sensor upsets its neighbours' innovations first.
    pub fn is_freezing(&self, i: usize) -> bool {
        self.cycles > 0 && 2 * self.run[i] >= self.cycles && self.moved(i)
    }

    fn moved(&self, i: usize) -> bool {
        self.high[i] - self.low[i] > self.motion[i]
    }

    /// One cycle's readings `y` and the filter's prediction of them; returns the first
    /// sensor among `candidates` whose run is frozen.
    pub fn observe(
        &mut self,
        y: &[f64; NY],
        predicted: &[f64; NY],
        candidates: &[bool; NY],
    ) -> Option<usize> {
        for i in 0..NY {
            let same = self
                .last
                .is_some_and(|last| last[i].to_bits() == y[i].to_bits());
            if same {
                self.run[i] = self.run[i].saturating_add(1);
                self.low[i] = self.low[i].min(predicted[i]);
                self.high[i] = self.high[i].max(predicted[i]);
            } else {
                self.run[i] = 0;
                self.low[i] = predicted[i];
                self.high[i] = predicted[i];
            }
        }
        self.last = Some(*y);
        (0..NY).find(|&i| candidates[i] && self.is_frozen(i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_reading_is_frozen_only_once_the_prediction_moves() {
        let mut frozen = FrozenReadings::new(3, [0.5; NY]);
        let all = [true; NY];
        let y = [1.0; NY];
        // Held, the prediction still: not frozen however long.
        for _ in 0..10 {
            assert_eq!(frozen.observe(&y, &[1.0; NY], &all), None);
        }
        // The prediction walks away from the held value: frozen once it spans 0.5.
        let mut p = [1.0; NY];
        let mut found = None;
        for _ in 0..10 {
            p[4] += 0.2;
            found = found.or(frozen.observe(&y, &p, &all));
        }
        assert_eq!(found, Some(4));
    }

    #[test]
    fn a_changing_reading_or_a_restart_starts_the_run_again() {
        let mut frozen = FrozenReadings::new(3, [0.0; NY]);
        let all = [true; NY];
        let mut p = [0.0; NY];
        for k in 0..3 {
            p[0] = f64::from(k);
            assert_eq!(frozen.observe(&[1.0; NY], &p, &all), None);
        }
        frozen.restart();
        let mut y = [1.0; NY];
        y[0] = 2.0;
        for k in 0..3 {
            p[0] = f64::from(k);
            assert_eq!(frozen.observe(&y, &p, &all), None, "cycle {k}");
        }
        p[0] = 5.0;
        assert_eq!(frozen.observe(&y, &p, &all), Some(0));
        // Not a candidate (flagged already, or not fitted): not reported.
        let mut none = [true; NY];
        none[0] = false;
        assert_eq!(frozen.observe(&y, &p, &none), None);
    }
}
