//! Real-time runs on a host quiet enough for their timing to say something of suspd. The
//! host's stalls are measured beside each run ([`crate::host_stalls`]), and a run the host
//! disturbed runs again, a bounded number of times: one of them must stand.
//!
//! - [`on_a_quiet_host`]: a run whose host stalled past
//!   [`crate::host_stalls::HOST_STALL_LIMIT`] of it has said nothing of suspd's timing.
//! - [`unless_the_host_explains`]: a figure off its bound is the host's when the host
//!   stalled, beside it, longer than the bound allows (in the emulated VM, whose timer alone
//!   comes late 2-3 % of the time, a share says little; one long stall says enough). One
//!   run off without such a stall is allowed, a second fails, so a test may allow the host
//!   more runs: each further one it took carries its stall.

use crate::host_stalls::{StallProbe, StallRecord};
use crate::realtime::RealtimePlan;
use std::time::{Duration, Instant};

/// The host's stalls beside one run.
#[derive(Debug, Clone)]
pub struct Beside {
    /// What the probe saw.
    pub stalls: StallRecord,
    /// The run's length, s.
    pub seconds: f64,
}

impl Beside {
    /// Why the run says nothing of suspd's timing, when the host stalled past the limit.
    pub fn too_busy(&self) -> Option<String> {
        self.stalls.too_busy(self.seconds)
    }

    /// Why a figure that is off may be the host's: a stall longer than `budget` beside it.
    pub fn stalled_longer_than(&self, budget: Duration) -> Option<String> {
        let longest = self.stalls.longest_ns();
        (u128::from(longest) > budget.as_nanos()).then(|| {
            format!(
                "the host stalled {:.1} ms at once, longer than the {:.1} ms the figure allows ({})",
                longest as f64 * 1e-6,
                budget.as_secs_f64() * 1e3,
                self.summary()
            )
        })
    }

    /// One line: the share stalled, how many stalls and the longest.
    pub fn summary(&self) -> String {
        format!(
            "the host stalled {:.2} % of it ({} stalls over 1 ms, longest {:.1} ms)",
            100.0 * self.stalls.stalled_share(self.seconds),
            self.stalls.stalls.len(),
            self.stalls.longest_ns() as f64 * 1e-6
        )
    }
}

/// `run` with the probe beside it, on the CPUs `plan` pins the run to.
pub fn beside_the_probe<T>(plan: &RealtimePlan, run: impl FnOnce() -> T) -> (T, Beside) {
    let probe = StallProbe::start(plan).expect("the stall probe starts");
    let started = Instant::now();
    let result = run();
    let stalls = probe.stop();
    let seconds = started.elapsed().as_secs_f64();
    (result, Beside { stalls, seconds })
}

/// Runs of a real-time test whose host may be too busy: the first and at most four more.
/// A CI run met three 60 s soaks in a row on a host stalled 24 %, 15 % and 4 % of each.
pub const ATTEMPTS: usize = 5;

/// Between a run on a host stalled past the limit and the next: the host's busy spells last
/// minutes, and a run at once would meet the same one.
pub const BUSY_PAUSE: Duration = Duration::from_secs(20);

/// `attempt` (its result and why its host was too busy, or `None`) until one finds the host
/// quiet, at most [`ATTEMPTS`] times with [`BUSY_PAUSE`] between; panics naming `what` and
/// the hosts' stalls otherwise.
pub fn until_the_host_is_quiet<T>(what: &str, attempt: impl FnMut() -> (T, Option<String>)) -> T {
    within_attempts(what, ATTEMPTS, BUSY_PAUSE, attempt)
}

/// `attempt` until it finds the host quiet, at most `attempts` times, `pause` between.
fn within_attempts<T>(
    what: &str,
    attempts: usize,
    pause: Duration,
    mut attempt: impl FnMut() -> (T, Option<String>),
) -> T {
    let mut busy = Vec::new();
    for n in 0..attempts {
        if n > 0 {
            std::thread::sleep(pause);
        }
        match attempt() {
            (result, None) => return result,
            (_, Some(why)) => {
                eprintln!(
                    "{what}: run {} of at most {attempts} said nothing: {why}",
                    n + 1
                );
                busy.push(why);
            }
        }
    }
    panic!("{what}, in all {attempts} runs: {busy:#?}");
}

/// `attempt`, a real-time run at `plan`, with the probe beside it, until it finds the host
/// quiet ([`until_the_host_is_quiet`]).
pub fn on_a_quiet_host<T>(what: &str, plan: &RealtimePlan, mut attempt: impl FnMut() -> T) -> T {
    until_the_host_is_quiet(what, || {
        let (result, beside) = beside_the_probe(plan, &mut attempt);
        eprintln!("{what}: {}", beside.summary());
        (result, beside.too_busy())
    })
}

/// `attempt`, a real-time run at `plan` with the probe beside it, returning its result and
/// what is off its bounds (`None`: nothing). Off, and the host stalled longer than `budget`
/// beside it: the run is the host's and runs again, at most `attempts` runs in all. Off
/// without such a stall runs again once (a burst of shorter stalls, or one the probe's CPU
/// did not feel, may still be the host's); a second such run fails.
pub fn unless_the_host_explains<T>(
    what: &str,
    plan: &RealtimePlan,
    budget: Duration,
    attempts: usize,
    mut attempt: impl FnMut() -> (T, Option<String>),
) -> T {
    let mut unexplained = 0;
    // The stalls that disturb these runs are single ones, not spells: no pause.
    within_attempts(what, attempts, Duration::ZERO, || {
        let ((result, off), beside) = beside_the_probe(plan, &mut attempt);
        eprintln!("{what}: {}", beside.summary());
        match off {
            None => (result, None),
            Some(off) => match beside.stalled_longer_than(budget) {
                Some(stall) => (result, Some(format!("{off}; {stall}"))),
                None => {
                    unexplained += 1;
                    assert!(
                        unexplained < 2,
                        "{what}: {off}, the second run off its bounds with no host stall beside it longer than {budget:?}: {}",
                        beside.summary()
                    );
                    let why = format!(
                        "{off}; no host stall longer than {budget:?} beside it ({}): the one run allowed so",
                        beside.summary()
                    );
                    (result, Some(why))
                }
            },
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_busy_host_runs_again_and_three_busy_hosts_fail() {
        let mut runs = 0;
        let third = within_attempts("a test", 3, Duration::ZERO, || {
            runs += 1;
            (runs, (runs < 3).then(|| "busy".to_string()))
        });
        assert_eq!((third, runs), (3, 3));
        let failed = std::panic::catch_unwind(|| {
            within_attempts("a test", 3, Duration::ZERO, || {
                ((), Some("busy".to_string()))
            })
        });
        assert!(failed.is_err());
    }

    #[test]
    fn one_run_off_with_no_long_stall_beside_it_runs_again_and_a_second_fails() {
        let plan = RealtimePlan::off("a unit test");
        // No stall of a few milliseconds' runs is longer than an hour.
        let budget = Duration::from_secs(3600);
        let mut runs = 0;
        let second = unless_the_host_explains("a test", &plan, budget, 5, || {
            runs += 1;
            (runs, (runs == 1).then(|| "off".to_string()))
        });
        assert_eq!(second, 2);
        let failed = std::panic::catch_unwind(|| {
            unless_the_host_explains("a test", &plan, budget, 5, || ((), Some("off".to_string())))
        });
        assert!(failed.is_err());
    }

    #[test]
    fn a_quiet_first_run_is_the_only_run() {
        let mut runs = 0;
        until_the_host_is_quiet("a test", || {
            runs += 1;
            ((), None)
        });
        assert_eq!(runs, 1);
    }
}
