//! Keeps the fixed-rate schedule in phase with the sensor sets: each cycle should run a
//! short, fixed time after its set arrives, so the command reaches the actuators within the
//! cycle whatever the start-up delays were.
//!
//! The slack of a cycle is how long its set waited (deadline minus arrival). Every window of
//! fresh sets, the schedule is moved so that their median slack equals the target offset:
//! the median follows the sets' real phase and ignores the odd delayed one. Slacks are taken
//! modulo the period into the period centred on the target, (offset - P/2, offset + P/2]:
//! a set that arrived just after the previous deadline reads as late, not as a whole
//! period early, and a target anywhere in the period is a fixed point of the correction
//! (wrapping into (-P/2, P/2] instead could never settle on a target past P/2).

/// The phase tracker of one fixed-rate loop.
#[derive(Debug, Clone)]
pub struct PhaseLock {
    period_ns: i64,
    offset_ns: i64,
    window: usize,
    slacks: [i64; WINDOW_MAX],
    seen: usize,
    locked: bool,
}

/// The longest window: the slacks live in a fixed array, so the loop never allocates.
pub const WINDOW_MAX: usize = 64;

impl PhaseLock {
    /// Target: each cycle `offset_ns` after its set; corrections every `window` fresh sets
    /// (at most [`WINDOW_MAX`]).
    pub fn new(period_ns: u64, offset_ns: u64, window: usize) -> Self {
        Self {
            period_ns: period_ns as i64,
            offset_ns: offset_ns as i64,
            window: window.clamp(1, WINDOW_MAX),
            slacks: [0; WINDOW_MAX],
            seen: 0,
            locked: false,
        }
    }

    /// A cycle scheduled at `deadline_ns` used a set that arrived at `arrival_ns` (same
    /// clock). Returns the shift to add to the following deadlines, in ns (negative: earlier).
    pub fn observe(&mut self, deadline_ns: u64, arrival_ns: u64) -> i64 {
        let slack = self.wrapped(deadline_ns as i64 - arrival_ns as i64);
        if !self.locked {
            // The first set: lock at once.
            self.locked = true;
            return self.offset_ns - slack;
        }
        self.slacks[self.seen] = slack;
        self.seen += 1;
        if self.seen < self.window {
            return 0;
        }
        self.seen = 0;
        let window = &mut self.slacks[..self.window];
        window.sort_unstable();
        let median = window[self.window / 2];
        // At most a quarter period per window, so one odd window cannot throw the loop far.
        let limit = self.period_ns / 4;
        (self.offset_ns - median).clamp(-limit, limit)
    }

    fn wrapped(&self, slack: i64) -> i64 {
        let p = self.period_ns;
        let from_target = (slack - self.offset_ns).rem_euclid(p);
        let centred = if from_target > p / 2 {
            from_target - p
        } else {
            from_target
        };
        self.offset_ns + centred
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 2_000_000;
    const OFFSET: u64 = 150_000;

    /// Runs a loop against sets sent every period at `phase` ns, each delayed by
    /// `delay(k)`; returns the slack of the last cycles.
    fn settle(initial_deadline: u64, phase: u64, delay: impl Fn(u64) -> u64) -> Vec<i64> {
        settle_at(OFFSET, initial_deadline, phase, delay)
    }

    fn settle_at(
        offset: u64,
        initial_deadline: u64,
        phase: u64,
        delay: impl Fn(u64) -> u64,
    ) -> Vec<i64> {
        let mut lock = PhaseLock::new(P, offset, 25);
        let mut deadline = initial_deadline;
        let mut slacks = Vec::new();
        let mut used = None;
        for k in 0..2_000u64 {
            // The newest set that arrived before the deadline, if the loop has not used it.
            let newest = (0..=k + 12)
                .rev()
                .map(|j| (j, phase + j * P + delay(j)))
                .find(|(_, arrival)| *arrival <= deadline)
                .filter(|(j, _)| used != Some(*j));
            if let Some((j, arrival)) = newest {
                used = Some(j);
                slacks.push(deadline as i64 - arrival as i64);
                let shift = lock.observe(deadline, arrival);
                deadline = (deadline as i64 + P as i64 + shift) as u64;
            } else {
                deadline += P;
            }
        }
        slacks.split_off(slacks.len() - 100)
    }

    #[test]
    fn a_late_start_is_pulled_in_to_the_offset() {
        // Locked on a first set that came 700 us late: later sets are on time.
        let slacks = settle(10 * P, 0, |j| if j == 9 { 700_000 } else { 0 });
        assert!(
            slacks.iter().all(|s| (*s - OFFSET as i64).abs() <= 1),
            "{slacks:?}"
        );
    }

    #[test]
    fn any_start_phase_settles_at_the_offset() {
        for start in (0..P).step_by(97_003) {
            let slacks = settle(10 * P + start, 333_000, |_| 0);
            assert!(
                slacks.iter().all(|s| (*s - OFFSET as i64).abs() <= 1),
                "start {start}: {slacks:?}"
            );
        }
    }

    #[test]
    fn every_offset_suspd_accepts_settles_from_any_start() {
        // daemon.sensor_wait is accepted in (0, 0.9) of the period.
        for share in [0.01, 0.075, 0.3, 0.45, 0.5, 0.55, 0.7, 0.85, 0.89] {
            let offset = (P as f64 * share) as u64;
            for start in (0..P).step_by(211_001) {
                let slacks = settle_at(offset, 10 * P + start, 333_000, |_| 0);
                assert!(
                    slacks.iter().all(|s| (*s - offset as i64).abs() <= 1),
                    "sensor_wait {share}, start {start}: {slacks:?}"
                );
            }
        }
    }

    #[test]
    fn jitter_does_not_drag_the_schedule_late() {
        // One set in five is 400 us late, one in 50 is 1.2 ms late: the on-time ones set
        // the phase, so they keep their 150 us of slack.
        let delay = |j: u64| match (j % 50, j % 5) {
            (0, _) => 1_200_000,
            (_, 0) => 400_000,
            _ => 0,
        };
        let slacks = settle(10 * P, 0, delay);
        let on_time = slacks.iter().filter(|s| **s == OFFSET as i64).count();
        assert!(on_time >= 75, "{slacks:?}");
    }

    #[test]
    fn corrections_are_bounded_per_window() {
        let mut lock = PhaseLock::new(P, OFFSET, 1);
        assert_eq!(lock.observe(1_000_000, 0), OFFSET as i64 - 1_000_000);
        // Then a set 900 us before the deadline: 750 us too early, limited to P/4.
        assert_eq!(lock.observe(10_900_000, 10_000_000), -(P as i64) / 4);
        // A set 100 us after the previous deadline reads as -100 us of slack, not 1.9 ms.
        assert_eq!(
            lock.observe(12_000_000, 10_100_000),
            OFFSET as i64 + 100_000
        );
    }
}
