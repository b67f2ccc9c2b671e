//! Failsafe timing of the fixed-rate loop under a mock clock: the schedule and the control
//! core together, fed by a chassis that publishes a STATE set every period. The cases are
//! the ones a shared machine produces only by chance: the controller held up for several
//! periods, the chassis going quiet, sets arriving late in a burst.

use std::cell::Cell;

use plant_emulator::frames::StateEncoder;
use suspd::controller::{ControllerCore, CoreConfig, DaemonState};
use suspd::laws::{build, LawConfig, LawName};
use suspd::runtime::schedule::{Clock, Schedule};
use suspd::Vehicle;

const P: u64 = 2_000_000;
const DT: f64 = 0.002;

/// Time moves when the loop sleeps (to its deadline, plus any stall armed for it).
#[derive(Default)]
struct MockClock {
    now: Cell<u64>,
    stall: Cell<Option<(u64, u64)>>,
}

impl Clock for MockClock {
    fn now_ns(&self) -> u64 {
        self.now.get()
    }
    fn sleep_until_ns(&self, deadline_ns: u64) {
        let mut now = self.now.get().max(deadline_ns);
        if let Some((at, length)) = self.stall.get() {
            if at <= now {
                now += length;
                self.stall.set(None);
            }
        }
        self.now.set(now);
    }
}

/// The loop and its chassis. Sets are due every period at `phase`; `arrival(k)` says when
/// set `k` reaches the controller (none: never sent).
struct Rig {
    clock: MockClock,
    schedule: Schedule,
    core: ControllerCore,
    chassis: StateEncoder,
    next_set: u64,
    overruns: u64,
    states: Vec<(u64, DaemonState)>,
}

impl Rig {
    fn new() -> Self {
        let law = build(LawName::Lqr, &LawConfig::default(), &Vehicle::default(), DT)
            .expect("default gains");
        Rig {
            clock: MockClock::default(),
            schedule: Schedule::new(0, P, 150_000),
            core: ControllerCore::new(law, CoreConfig::default()),
            chassis: StateEncoder::new(),
            next_set: 0,
            overruns: 0,
            states: Vec::new(),
        }
    }

    /// Runs until the clock passes `until_ns`.
    fn run(&mut self, until_ns: u64, arrival: impl Fn(u64) -> Option<u64>) {
        while self.clock.now_ns() < until_ns {
            let (woke, _) = self.schedule.wait(&self.clock);
            // Every set that has arrived by now is in the queue, in order.
            let mut newest = None;
            while let Some(at) = arrival(self.next_set) {
                if at > woke {
                    break;
                }
                let frames = self.chassis.encode(&[0.0; 16]);
                for frame in &frames {
                    self.core.on_frame(frame);
                }
                newest = Some(at);
                self.next_set += 1;
            }
            let out = self.core.cycle(DT);
            self.states.push((woke, out.state));
            self.clock.now.set(woke + 40_000);
            if self
                .schedule
                .advance(self.clock.now_ns(), newest.filter(|_| out.fresh))
                .is_some()
            {
                self.overruns += 1;
                self.core.note_overrun();
            }
        }
    }

    fn entered_failsafe_at(&self) -> Option<u64> {
        self.states
            .iter()
            .find(|(_, s)| *s == DaemonState::Failsafe)
            .map(|(t, _)| *t)
    }
}

/// Sets due at 0.7 ms into every period, on time.
fn on_time(k: u64) -> Option<u64> {
    Some(k * P + 700_000)
}

#[test]
fn a_controller_held_up_for_7_ms_overruns_once_and_stays_active() {
    let mut rig = Rig::new();
    rig.clock.stall.set(Some((100 * P, 7_000_000)));
    rig.run(300 * P, on_time);
    assert_eq!(rig.overruns, 1);
    // The queued sets are all taken after the stall: no cycle ran stale, so no failsafe.
    assert_eq!(rig.core.failsafe_entries(), 0);
    assert_eq!(rig.core.state(), DaemonState::Active);
}

#[test]
fn a_chassis_silent_for_three_periods_means_failsafe_at_the_third_stale_cycle() {
    let mut rig = Rig::new();
    // Sets 0..100 come; then nothing.
    rig.run(300 * P, |k| (k < 100).then(|| on_time(k)).flatten());
    let last_set = 99 * P + 700_000;
    let entered = rig.entered_failsafe_at().expect("failsafe");
    // Cycles run 150 µs after each set: the third one without a set is 3 periods after the
    // last set's cycle.
    assert_eq!(entered, last_set + 150_000 + 3 * P);
    assert_eq!(rig.core.failsafe_entries(), 1);
}

#[test]
fn a_burst_of_sets_two_periods_late_keeps_control_and_three_do_not() {
    // Sets 100 and 101 are held back and arrive together with set 102: two cycles run
    // without a set, fewer than the three that mean failsafe.
    let mut rig = Rig::new();
    rig.run(300 * P, |k| match k {
        100 | 101 => on_time(102),
        k => on_time(k),
    });
    assert_eq!(rig.core.failsafe_entries(), 0);
    assert_eq!(rig.core.state(), DaemonState::Active);
    // Held back one more period, the same burst is one stale cycle too many.
    let mut rig = Rig::new();
    rig.run(300 * P, |k| match k {
        100..=102 => on_time(103),
        k => on_time(k),
    });
    assert_eq!(rig.core.failsafe_entries(), 1);
}
