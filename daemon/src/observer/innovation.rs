//! χ² tests on each sensor's normalised innovation: the sum of ν²/S over a sliding window of
//! cycles. A sensor is flagged when its sum passes the threshold (the ride heights: their
//! own, lower one) and, for the sensors fitted at all four corners (ride heights, hub
//! accelerometers), also stands `peer_ratio` times above every other corner's: a rough road
//! the linear model follows less well raises all four together, a faulty sensor raises its
//! own. The largest such sum is flagged, one per cycle, and left out of the update; after a
//! flag every window starts again, since the innovations that follow come from another gain.
//! A flagged sensor is used again once its sum has stayed below the threshold for the
//! configured run of cycles. A sensor whose reading froze ([`super::frozen`]) is flagged
//! through here too, and so is one the kinematic parity test names ([`super::isolation`]).

use super::model::NY;

/// Cycles of test pause per period of gap: the filter's slowest states (the seat's force)
/// take about this long to come back from a prediction through the gap.
pub const GAP_PAUSE_FACTOR: u32 = 4;

/// The tests of every sensor.
#[derive(Debug, Clone)]
pub struct InnovationMonitor {
    window: Vec<[f64; NY]>,
    next: usize,
    filled: usize,
    sums: [f64; NY],
    threshold: f64,
    ride_threshold: f64,
    peer_ratio: f64,
    clear_cycles: u32,
    start_cycles: u32,
    started: u32,
    flagged: [bool; NY],
    below: [u32; NY],
    flags: [u64; NY],
}

/// What the tests decided this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// Nothing.
    None,
    /// This sensor is flagged from now on.
    Flagged(usize),
    /// This sensor's reading is frozen while the car moves: flagged from now on.
    Frozen(usize),
    /// This sensor breaks the kinematic relations between the sensors: flagged from now on.
    Inconsistent(usize),
    /// This sensor is used again.
    Cleared(usize),
}

impl InnovationMonitor {
    /// Windows of `window` cycles (at least one), flag above `threshold` (the ride heights
    /// above `ride_threshold`; the sensors with peers only at `peer_ratio` times the other
    /// corners), clear after `clear_cycles` below it; no test in the first `start_cycles`
    /// after a start or reset.
    pub fn new(
        window: usize,
        threshold: f64,
        ride_threshold: f64,
        peer_ratio: f64,
        clear_cycles: u32,
        start_cycles: u32,
    ) -> Self {
        InnovationMonitor {
            window: vec![[0.0; NY]; window.max(1)],
            next: 0,
            filled: 0,
            sums: [0.0; NY],
            threshold,
            ride_threshold,
            peer_ratio,
            clear_cycles,
            start_cycles,
            started: 0,
            flagged: [false; NY],
            below: [0; NY],
            flags: [0; NY],
        }
    }

    /// The sensors flagged now.
    pub fn flagged(&self) -> &[bool; NY] {
        &self.flagged
    }

    /// How many times each sensor was flagged.
    pub fn flag_counts(&self) -> &[u64; NY] {
        &self.flags
    }

    /// Each sensor's windowed sum now.
    pub fn sums(&self) -> &[f64; NY] {
        &self.sums
    }

    /// Flags sensor `i` on another test's finding (its reading frozen): left out of the
    /// update and cleared as a χ² flag is.
    pub fn flag_frozen(&mut self, i: usize) -> Change {
        self.flagged[i] = true;
        self.below[i] = 0;
        self.flags[i] = self.flags[i].saturating_add(1);
        self.restart_windows();
        Change::Frozen(i)
    }

    /// Whether the tests run (the start-up wait is over).
    pub fn testing(&self) -> bool {
        self.started >= self.start_cycles
    }

    /// The threshold of sensor `i`'s sum.
    pub fn threshold_of(&self, i: usize) -> f64 {
        use super::model::sensor::RIDE;
        if (RIDE..RIDE + 4).contains(&i) {
            self.ride_threshold
        } else {
            self.threshold
        }
    }

    /// Flags sensor `i` on the kinematic parity test's finding: left out of the update and
    /// cleared as a χ² flag is.
    pub fn flag_by_parity(&mut self, i: usize) -> Change {
        self.flag_frozen(i);
        Change::Inconsistent(i)
    }

    /// The flag this cycle raised on sensor `from` moved to `to`, on the kinematic parity
    /// test's finding (the two move one relation alike, and the test tells them apart).
    pub fn reassign(&mut self, from: usize, to: usize) -> Change {
        self.flagged[from] = false;
        self.flags[from] = self.flags[from].saturating_sub(1);
        self.flag_by_parity(to)
    }

    /// A flagged sensor whose reading is still frozen: its run below the threshold starts
    /// again, so it is not used again while it stays frozen.
    pub fn hold(&mut self, i: usize) {
        self.below[i] = 0;
    }

    /// The first of sensor `i`'s corner group (ride heights, hub accelerometers), if it has one.
    fn peers(i: usize) -> Option<usize> {
        use super::model::sensor::{HUB, RIDE};
        [RIDE, HUB]
            .into_iter()
            .find(|group| (*group..*group + 4).contains(&i))
    }

    /// Sensor `i`'s sum is over its threshold and, with peers, `peer_ratio` times every other
    /// corner's.
    fn stands_out(&self, i: usize) -> bool {
        self.over(i)
            && Self::peers(i).is_none_or(|group| {
                (group..group + 4)
                    .filter(|&j| j != i)
                    .all(|j| self.sums[i] > self.peer_ratio * self.sums[j])
            })
    }

    fn over(&self, i: usize) -> bool {
        self.sums[i] > self.threshold_of(i)
    }

    fn restart_windows(&mut self) {
        self.window.iter_mut().for_each(|w| *w = [0.0; NY]);
        self.sums = [0.0; NY];
        self.next = 0;
        self.filled = 0;
    }

    /// A cycle without a test: the windows start again once the tests resume.
    pub fn pause(&mut self) {
        if self.filled > 0 {
            self.restart_windows();
        }
    }

    /// After a gap the estimate was predicted through: the innovations that follow measure
    /// that prediction and the filter's return from it, not a sensor, so the windows start
    /// again and the tests wait [`GAP_PAUSE_FACTOR`] times as many cycles as the gap lasted
    /// (at most the start-up wait).
    pub fn after_gap(&mut self, periods: u32) {
        self.restart_windows();
        let wait = periods
            .saturating_mul(GAP_PAUSE_FACTOR)
            .min(self.start_cycles);
        self.started = self.started.min(self.start_cycles - wait);
    }

    /// Forgets every window and flag (the filter starts again).
    pub fn reset(&mut self) {
        self.restart_windows();
        self.flagged = [false; NY];
        self.below = [0; NY];
        self.started = 0;
    }

    /// One cycle's normalised squared innovations `z2`; `tested` marks the sensors that take
    /// part (the car's fitted sensors); no new flag unless `may_flag`.
    pub fn observe(&mut self, z2: &[f64; NY], tested: &[bool; NY], may_flag: bool) -> Change {
        if self.started < self.start_cycles {
            self.started += 1;
            return Change::None;
        }
        let len = self.window.len();
        let slot = &mut self.window[self.next];
        for i in 0..NY {
            let z = if tested[i] { z2[i] } else { 0.0 };
            // A non-finite reading would poison the sum for good: count it as far out.
            let z = if z.is_finite() { z } else { self.threshold };
            self.sums[i] += z - slot[i];
            slot[i] = z;
        }
        self.next = (self.next + 1) % len;
        self.filled = (self.filled + 1).min(len);
        if self.filled < len {
            return Change::None;
        }
        let mut worst: Option<usize> = None;
        for i in (0..NY).filter(|&i| tested[i]) {
            let over = self.over(i);
            if self.flagged[i] {
                self.below[i] = if over {
                    0
                } else {
                    self.below[i].saturating_add(1)
                };
                continue;
            }
            if may_flag && self.stands_out(i) && worst.is_none_or(|w| self.sums[i] > self.sums[w]) {
                worst = Some(i);
            }
        }
        if let Some(i) = worst {
            self.flagged[i] = true;
            self.below[i] = 0;
            self.flags[i] = self.flags[i].saturating_add(1);
            self.restart_windows();
            return Change::Flagged(i);
        }
        if let Some(i) = (0..NY).find(|&i| self.flagged[i] && self.below[i] >= self.clear_cycles) {
            self.flagged[i] = false;
            self.below[i] = 0;
            self.restart_windows();
            return Change::Cleared(i);
        }
        Change::None
    }
}
