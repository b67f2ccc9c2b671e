//! The fixed-rate schedule: absolute deadlines one period apart, kept in phase with the
//! sensor sets ([`PhaseLock`]), and missed deadlines skipped instead of burst through. The
//! clock is injected, so the tests drive it with a mock clock through the cases a shared
//! machine produces only by chance (a stall of several periods, a set after its cycle, a
//! burst of late sets).

use super::clock;
use super::phase::PhaseLock;

/// What the schedule needs of time: a monotonic reading and an absolute sleep.
pub trait Clock {
    /// Nanoseconds on a monotonic clock.
    fn now_ns(&self) -> u64;
    /// Returns once `now_ns() >= deadline_ns`.
    fn sleep_until_ns(&self, deadline_ns: u64);
}

/// CLOCK_MONOTONIC and clock_nanosleep(TIMER_ABSTIME).
#[derive(Debug, Clone, Copy, Default)]
pub struct Monotonic;

impl Clock for Monotonic {
    fn now_ns(&self) -> u64 {
        clock::monotonic_ns()
    }

    fn sleep_until_ns(&self, deadline_ns: u64) {
        clock::sleep_until_ns(deadline_ns)
    }
}

/// A missed deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Overrun {
    /// Periods skipped to get back ahead of the clock.
    pub skipped: u64,
}

/// The deadlines of one fixed-rate loop.
#[derive(Debug, Clone)]
pub struct Schedule {
    period_ns: u64,
    deadline_ns: u64,
    phase: PhaseLock,
}

impl Schedule {
    /// First deadline one period after `now_ns`; each cycle aims to run `sensor_wait_ns`
    /// after its set arrives.
    pub fn new(now_ns: u64, period_ns: u64, sensor_wait_ns: u64) -> Self {
        Self {
            period_ns,
            deadline_ns: now_ns + period_ns,
            phase: PhaseLock::new(period_ns, sensor_wait_ns, 25),
        }
    }

    /// The next cycle's deadline.
    pub fn deadline_ns(&self) -> u64 {
        self.deadline_ns
    }

    /// Sleeps until the deadline; returns the wake-up time and its lateness.
    pub fn wait(&self, clock: &impl Clock) -> (u64, u64) {
        clock.sleep_until_ns(self.deadline_ns);
        let woke = clock.now_ns();
        (woke, woke.saturating_sub(self.deadline_ns))
    }

    /// After a cycle: `set_arrival_ns` is when the set it used arrived, if it used a fresh
    /// one. Moves to the next deadline (phase-corrected); if that has passed already at
    /// `now_ns`, skips the periods that passed and reports the overrun.
    pub fn advance(&mut self, now_ns: u64, set_arrival_ns: Option<u64>) -> Option<Overrun> {
        let shift =
            set_arrival_ns.map_or(0, |arrival| self.phase.observe(self.deadline_ns, arrival));
        self.deadline_ns = self
            .deadline_ns
            .saturating_add_signed(self.period_ns as i64 + shift);
        if now_ns <= self.deadline_ns {
            return None;
        }
        let skipped = (now_ns - self.deadline_ns) / self.period_ns + 1;
        self.deadline_ns += skipped * self.period_ns;
        Some(Overrun { skipped })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::{Cell, RefCell};

    const P: u64 = 2_000_000;
    const WAIT: u64 = 150_000;

    /// Time moves only when the loop sleeps or a test says so; a stall scheduled at a time
    /// holds the sleeper that long past its deadline.
    #[derive(Default)]
    struct MockClock {
        now: Cell<u64>,
        stalls: RefCell<Vec<(u64, u64)>>,
    }

    impl MockClock {
        fn stall_at(&self, at_ns: u64, for_ns: u64) {
            self.stalls.borrow_mut().push((at_ns, for_ns));
        }
        fn advance(&self, ns: u64) {
            self.now.set(self.now.get() + ns);
        }
    }

    impl Clock for MockClock {
        fn now_ns(&self) -> u64 {
            self.now.get()
        }
        fn sleep_until_ns(&self, deadline_ns: u64) {
            let mut now = self.now.get().max(deadline_ns);
            let mut stalls = self.stalls.borrow_mut();
            if let Some(i) = stalls.iter().position(|(at, _)| *at <= now) {
                now += stalls.remove(i).1;
            }
            self.now.set(now);
        }
    }

    #[test]
    fn a_long_stall_is_one_overrun_that_skips_the_lost_periods_without_a_burst() {
        let clock = MockClock::default();
        let mut schedule = Schedule::new(0, P, WAIT);
        let mut wakes = Vec::new();
        let mut overruns = Vec::new();
        clock.stall_at(20 * P, 7_000_000);
        for _ in 0..40 {
            let (woke, _) = schedule.wait(&clock);
            wakes.push(woke);
            clock.advance(50_000); // the cycle's work
            if let Some(o) = schedule.advance(clock.now_ns(), None) {
                overruns.push((woke, o.skipped));
            }
        }
        // The 7 ms stall holds the cycle due at 20 P until 20 P + 7 ms: the deadlines at
        // 21, 22 and 23 P have passed by then, so three periods go and the next cycle runs
        // at 24 P, on the old grid, with every later one a period apart.
        assert_eq!(overruns, vec![(20 * P + 7_000_000, 3)]);
        let after: Vec<u64> = wakes.iter().copied().filter(|w| *w > 20 * P).collect();
        assert_eq!(after[..2], [20 * P + 7_000_000, 24 * P]);
        assert!(
            after[1..].windows(2).all(|w| w[1] - w[0] == P),
            "no burst to catch up: {after:?}"
        );
    }

    #[test]
    fn deadlines_lock_on_the_sets_and_hold_the_sensor_wait() {
        let clock = MockClock::default();
        let mut schedule = Schedule::new(0, P, WAIT);
        // Sets arrive at 0.7 ms into every period.
        let phase = 700_000;
        let mut slack = Vec::new();
        for _ in 0..200 {
            let (woke, _) = schedule.wait(&clock);
            let arrival = (woke.saturating_sub(phase) / P) * P + phase;
            slack.push(woke as i64 - arrival as i64);
            clock.advance(30_000);
            assert_eq!(schedule.advance(clock.now_ns(), Some(arrival)), None);
        }
        assert!(
            slack[1..].iter().all(|s| *s == WAIT as i64),
            "every cycle after the first runs sensor_wait after its set: {slack:?}"
        );
    }

    #[test]
    fn a_set_after_its_cycle_does_not_move_the_schedule() {
        let clock = MockClock::default();
        let mut schedule = Schedule::new(0, P, WAIT);
        let phase = 300_000;
        let mut deadlines = Vec::new();
        for k in 0..100u64 {
            let (woke, _) = schedule.wait(&clock);
            deadlines.push(schedule.deadline_ns());
            clock.advance(20_000);
            // Every tenth set comes 1.2 ms late, after the cycle that should have used it:
            // that cycle runs without it, and the next one uses the late set.
            let on_time = (woke.saturating_sub(phase) / P) * P + phase;
            let arrival = (k % 10 != 3).then_some(on_time);
            schedule.advance(clock.now_ns(), arrival);
        }
        let tail = &deadlines[50..];
        assert!(
            tail.iter().all(|d| (d + P - phase) % P == WAIT),
            "the on-time sets hold the phase: {tail:?}"
        );
    }

    #[test]
    fn a_burst_of_late_sets_moves_the_phase_at_most_a_quarter_period_a_window() {
        let clock = MockClock::default();
        let mut schedule = Schedule::new(0, P, WAIT);
        let mut deadlines = vec![];
        for k in 0..400u64 {
            let (woke, _) = schedule.wait(&clock);
            deadlines.push(schedule.deadline_ns());
            clock.advance(20_000);
            // From cycle 100 on, 60 sets in a row arrive 1 ms later than before.
            let delay = if (100..160).contains(&k) {
                1_000_000
            } else {
                0
            };
            let arrival = (woke.saturating_sub(delay) / P) * P + delay.min(woke);
            schedule.advance(clock.now_ns(), Some(arrival));
        }
        let steps: Vec<i64> = deadlines
            .windows(2)
            .map(|w| w[1] as i64 - w[0] as i64 - P as i64)
            .collect();
        assert!(
            steps[1..].iter().all(|s| s.abs() <= (P / 4) as i64),
            "{steps:?}"
        );
        let tail = &deadlines[300..];
        assert!(
            tail.iter().all(|d| d % P == WAIT),
            "back on the sets' phase after the burst: {tail:?}"
        );
    }
}
