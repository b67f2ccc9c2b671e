//! `hil soak`: a long real-time run on a random rough road with random wire faults, both
//! processes' memory sampled throughout, and the checks a deployment needs to hold: every
//! injected fault counted, no failed process, no memory growth, no run of overruns that
//! the host's stalls (measured beside the run, [`crate::host_stalls`]) do not explain.

use std::path::PathBuf;
use std::time::Instant;

use rand_distr::{Distribution, Open01};
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::hil_run::{self, HilError, HilRun, Running};
use crate::host_stalls::{StallProbe, StallRecord};
use crate::plot::{line_plot, Series};
use crate::realtime::RealtimePlan;
use crate::report::Report;
use suspd::runtime::stats::OverrunStreak;

/// What `hil soak` runs.
#[derive(Debug, Clone)]
pub struct SoakSpec {
    /// Length of the road, s.
    pub duration_s: f64,
    /// Seed of the road and of the fault schedule.
    pub seed: u64,
    /// Law name.
    pub controller: String,
    /// As [`HilRun::bus`].
    pub bus: Option<String>,
    /// Output directory.
    pub out: PathBuf,
    /// Directory holding the `suspd` and `plant-emulator` binaries.
    pub bin_dir: PathBuf,
    /// Scheduling of both processes.
    pub realtime: RealtimePlan,
}

/// The random part of a soak, drawn from its seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Road profile, an ISO 8608 class.
    pub road: String,
    /// Forward speed, m/s.
    pub speed: f64,
    /// Wire faults as `plant-emulator run --inject` takes them, in time order.
    pub faults: Vec<String>,
}

/// Quiet road before the first fault and after the last, s: arming and the last recovery.
const QUIET_S: f64 = 2.0;
/// Road between one fault's end and the next one's start, s: at least the recovery run.
const GAP_S: (f64, f64) = (1.0, 4.0);

/// The schedule's fault kinds, each with its range of durations, s.
const KINDS: [(&str, (f64, f64)); 10] = [
    ("drop", (0.02, 0.3)),
    ("bad-crc", (0.02, 0.3)),
    ("stuck-counter", (0.02, 0.3)),
    ("counter-jump", (0.01, 0.01)),
    ("out-of-range", (0.02, 0.3)),
    ("wrong-length", (0.02, 0.3)),
    ("flood", (0.1, 1.0)),
    ("delay", (0.2, 1.0)),
    ("burst", (0.1, 0.5)),
    ("duplicate", (0.02, 0.2)),
];

/// The road and fault schedule of a soak of `duration_s` with `seed`: faults of random
/// kinds one after another, never overlapping, with quiet road between them.
pub fn plan(duration_s: f64, seed: u64) -> Plan {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut uniform = |(lo, hi): (f64, f64)| {
        let u: f64 = Open01.sample(&mut rng);
        lo + (hi - lo) * u
    };
    let class = ["B", "C", "D"][(uniform((0.0, 3.0)) as usize).min(2)];
    let speed = (uniform((10.0, 30.0)) * 10.0).round() / 10.0;
    let mut faults = Vec::new();
    let mut t = QUIET_S;
    loop {
        let (kind, durations) =
            KINDS[(uniform((0.0, KINDS.len() as f64)) as usize).min(KINDS.len() - 1)];
        let length = (uniform(durations) * 100.0).round() / 100.0;
        if t + length > duration_s - QUIET_S {
            break;
        }
        let args = match kind {
            "drop" => format!(":{}", (uniform((0.0, 4.0)) as usize).min(3)),
            "delay" => format!(":{}:50", uniform((1.0, 10.0)).round()),
            "burst" => format!(":{}", if uniform((0.0, 1.0)) < 0.5 { 2 } else { 3 }),
            _ => String::new(),
        };
        faults.push(format!("{kind}@{t:.2}+{length:.2}{args}"));
        t = ((t + length + uniform(GAP_S)) * 100.0).round() / 100.0;
    }
    Plan {
        road: format!("iso8608:{class}"),
        speed,
        faults,
    }
}

/// The kind of fault an injected `KIND@...` is.
fn kind_of(fault: &str) -> &str {
    fault.split('@').next().unwrap_or(fault)
}

/// suspd's fault counter that each fault kind lands in, and how many of the frames the
/// emulator touched it must count at least: the share, and frames per fault taken off
/// (a stuck counter's first frame is still in sequence).
fn counted_as(kind: &str) -> (&'static str, f64, u64) {
    match kind {
        "bad-crc" => ("BadCrc", 1.0, 0),
        "wrong-length" => ("BadLength", 1.0, 0),
        "out-of-range" => ("OutOfRange", 1.0, 0),
        "flood" => ("UnknownId", 1.0, 0),
        "stuck-counter" => ("CounterRepeat", 0.9, 1),
        "duplicate" => ("CounterRepeat", 0.9, 0),
        "counter-jump" => ("CounterJump", 1.0, 0),
        // A set short of a frame, late or held back is a cycle without a set: at least one
        // per fault, whatever the share of its sets.
        _ => ("SensorTimeout", 0.0, 0),
    }
}

/// One of suspd's fault counters against the faults that feed it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CounterCheck {
    /// suspd's counter.
    pub counter: String,
    /// The injected faults that land in it.
    pub faults: Vec<String>,
    /// The frames (sets) they touched, as the emulator counted them.
    pub affected: u64,
    /// The least suspd must have counted.
    pub least: u64,
    /// What it counted.
    pub counted: u64,
}

/// One RSS sample of both processes.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct RssSample {
    /// Since the emulator started, s.
    pub t_s: f64,
    /// suspd's resident set, kB.
    pub suspd_kb: u64,
    /// The emulator's, kB.
    pub emulator_kb: u64,
}

/// A soak's outcome: what ran, what was counted, and each check.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SoakReport {
    /// Seed.
    pub seed: u64,
    /// The road and faults.
    pub plan: Plan,
    /// Per suspd counter fed by faults.
    pub counters: Vec<CounterCheck>,
    /// Failsafe entries on the road.
    pub failsafe_entries: u64,
    /// Recoveries from failsafe.
    pub failsafe_exits: u64,
    /// Missed deadlines on the road.
    pub overruns: u64,
    /// The most in a row.
    pub longest_overrun_streak: u64,
    /// The car's actuator-watchdog trips, s into the road.
    pub watchdog_trips_s: Vec<f64>,
    /// suspd's streaks of more than [`OVERRUN_STREAK_LIMIT`] overruns, each with the host
    /// stall it coincided with, if any.
    pub long_streaks: Vec<StreakVerdict>,
    /// The host's stalls, measured beside the run.
    pub host_stalls: StallRecord,
    /// Time the host stalled, share of the run.
    pub host_stalled_share: f64,
    /// RSS of both processes, once a second.
    pub rss: Vec<RssSample>,
    /// Samples before this are warm-up, s.
    pub warm_up_s: f64,
    /// Largest RSS after warm-up minus RSS at its end, kB.
    pub suspd_rss_growth_kb: i64,
    /// The same for the emulator.
    pub emulator_rss_growth_kb: i64,
    /// Checks of suspd and the emulator that failed, each a sentence. On a host too busy,
    /// a streak of overruns beside no stall the probe saw is not one of them.
    pub failures: Vec<String>,
    /// Why the host stalled too much of the run for its timing to say anything of suspd;
    /// the soak passed only when this is `None` and `failures` is empty.
    pub host_too_busy: Option<String>,
}

impl SoakReport {
    /// Every reason the soak did not pass: [`Self::failures`] and [`Self::host_too_busy`].
    pub fn verdicts(&self) -> Vec<String> {
        self.failures
            .iter()
            .cloned()
            .chain(self.host_too_busy.clone())
            .collect()
    }
}

/// A long streak of overruns and whether the host explains it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StreakVerdict {
    /// When, s after the first sample of the stall probe.
    pub at_s: f64,
    /// Overruns in a row.
    pub overruns: u64,
    /// The longest host stall that overlapped it (or the period before it), ms; `None`:
    /// no stall of the host did, so the streak is suspd's own.
    pub host_stall_ms: Option<f64>,
}

/// RSS growth allowed after warm-up, kB.
pub const RSS_GROWTH_LIMIT_KB: i64 = 1024;
/// Overruns in a row allowed outside the host's stalls (the schedule injects no stalls of
/// suspd).
pub const OVERRUN_STREAK_LIMIT: u64 = 2;
/// suspd's period at its default rate, ns: a stall in the period before a late cycle
/// delays it too.
const PERIOD_NS: u64 = 2_000_000;

/// Resident set of a process, kB (`VmRSS`); `None` once it has gone.
fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|kb| kb.parse().ok())
}

/// Runs the soak, writes `soak.json` and `rss.svg` beside the run's own files, and returns
/// the report (its `failures` say whether it passed); `progress` sees elapsed seconds.
pub fn soak(spec: &SoakSpec, mut progress: impl FnMut(f64)) -> Result<SoakReport, HilError> {
    let plan = plan(spec.duration_s, spec.seed);
    let run_spec = HilRun {
        controller: spec.controller.clone(),
        road: plan.road.clone(),
        speed: plan.speed,
        seed: spec.seed,
        duration: Some(spec.duration_s),
        rate_hz: None,
        lockstep: false,
        frame_triggered: false,
        measurements: "sensor".into(),
        bus: spec.bus.clone(),
        out: spec.out.clone(),
        bin_dir: spec.bin_dir.clone(),
        realtime: spec.realtime.clone(),
        sensor_faults: Vec::new(),
        inject: plan.faults.clone(),
        suspd_config: None,
        secoc: false,
    };
    let probe = StallProbe::start(&spec.realtime)
        .map_err(hil_run::io("cannot start the host stall probe".to_string()))?;
    let probe_started_ns = suspd::runtime::clock::monotonic_ns();
    let mut rss = Vec::new();
    // From the emulator's start, as `elapsed_s` (suspd's start-up comes before it).
    let mut next_sample: Option<Instant> = None;
    let report = hil_run::run(
        &run_spec,
        hil_run::choose_bus(spec.bus.as_deref())?,
        |running: &Running| {
            progress(running.elapsed_s);
            let due = next_sample.get_or_insert_with(Instant::now);
            if Instant::now() < *due {
                return;
            }
            *due += std::time::Duration::from_secs(1);
            if let (Some(suspd_kb), Some(emulator_kb)) =
                (rss_kb(running.suspd_pid), rss_kb(running.emulator_pid))
            {
                rss.push(RssSample {
                    t_s: running.elapsed_s,
                    suspd_kb,
                    emulator_kb,
                });
            }
        },
    );
    let host_stalls = probe.stop();
    let soak = judge(
        spec,
        plan,
        &report?,
        rss,
        Stalls {
            record: host_stalls,
            started_ns: probe_started_ns,
        },
    );
    let write = |name: &str, text: String| {
        let path = spec.out.join(name);
        std::fs::write(&path, text).map_err(hil_run::io(format!("cannot write {}", path.display())))
    };
    write(
        "soak.json",
        serde_json::to_string_pretty(&soak).unwrap_or_default() + "\n",
    )?;
    write("rss.svg", rss_plot(&soak))?;
    Ok(soak)
}

/// The host's stalls over a soak and when their probe started, CLOCK_MONOTONIC ns.
struct Stalls {
    record: StallRecord,
    started_ns: u64,
}

/// Each of suspd's streaks over the limit, with the longest host stall in or just before it.
fn attribute(streaks: &[OverrunStreak], stalls: &Stalls) -> Vec<StreakVerdict> {
    streaks
        .iter()
        .filter(|streak| streak.overruns > OVERRUN_STREAK_LIMIT)
        .map(|streak| {
            let from = streak.began_ns.saturating_sub(PERIOD_NS);
            StreakVerdict {
                at_s: streak.began_ns.saturating_sub(stalls.started_ns) as f64 * 1e-9,
                overruns: streak.overruns,
                host_stall_ms: stalls
                    .record
                    .stalls
                    .iter()
                    .filter(|stall| stall.overlaps(from, streak.ended_ns))
                    .map(|stall| stall.late_ns() as f64 * 1e-6)
                    .reduce(f64::max),
            }
        })
        .collect()
}

/// The checks of a finished soak.
fn judge(
    spec: &SoakSpec,
    plan: Plan,
    report: &Report,
    rss: Vec<RssSample>,
    stalls: Stalls,
) -> SoakReport {
    let faults = &report.faults;
    let mut failures = Vec::new();
    let mut counters: Vec<CounterCheck> = Vec::new();
    for (i, fault) in faults.injected.iter().enumerate() {
        let (counter, share, off) = counted_as(kind_of(fault));
        let affected = faults.injected_affected.get(i).copied().unwrap_or(0);
        if affected == 0 {
            failures.push(format!("{fault}: the emulator touched no frame"));
        }
        let least = ((affected.saturating_sub(off)) as f64 * share).floor() as u64;
        let least = least.max(1);
        let check = match counters.iter_mut().position(|c| c.counter == counter) {
            Some(at) => &mut counters[at],
            None => {
                counters.push(CounterCheck {
                    counter: counter.into(),
                    faults: Vec::new(),
                    affected: 0,
                    least: 0,
                    counted: faults.rejected_by_kind.get(counter).copied().unwrap_or(0),
                });
                counters.last_mut().expect("just pushed")
            }
        };
        check.faults.push(fault.clone());
        check.affected += affected;
        check.least += least;
    }
    for c in &counters {
        if c.counted < c.least {
            failures.push(format!(
                "{}: counted {} of the {} frames {} touched (at least {} expected)",
                c.counter,
                c.counted,
                c.affected,
                c.faults.len(),
                c.least
            ));
        }
    }
    let warm_up_s = (spec.duration_s / 5.0).min(10.0);
    let growth = |kb: fn(&RssSample) -> u64| -> i64 {
        let after: Vec<u64> = rss.iter().filter(|s| s.t_s >= warm_up_s).map(kb).collect();
        match (after.first(), after.iter().max()) {
            (Some(&first), Some(&max)) => max as i64 - first as i64,
            _ => 0,
        }
    };
    let suspd_rss_growth_kb = growth(|s| s.suspd_kb);
    let emulator_rss_growth_kb = growth(|s| s.emulator_kb);
    if rss.iter().filter(|s| s.t_s >= warm_up_s).count() < 2 {
        failures.push(format!(
            "fewer than two RSS samples after the {warm_up_s:.0} s warm-up"
        ));
    }
    for (who, growth) in [
        ("suspd", suspd_rss_growth_kb),
        ("plant-emulator", emulator_rss_growth_kb),
    ] {
        if growth >= RSS_GROWTH_LIMIT_KB {
            failures.push(format!(
                "{who}'s RSS grew {growth} kB after warm-up (limit {RSS_GROWTH_LIMIT_KB} kB)"
            ));
        }
    }
    // A panic on a thread other than main need not end the process: the logs say.
    for log in ["suspd.log", "emulator.log"] {
        let text = std::fs::read_to_string(spec.out.join(log)).unwrap_or_default();
        if let Some(line) = text.lines().find(|l| l.contains("panicked")) {
            failures.push(format!("{log}: {line}"));
        }
    }
    let long_streaks = attribute(&faults.long_overrun_streaks, &stalls);
    let host_too_busy = stalls.record.too_busy(spec.duration_s);
    // On a host stalled past its limit the probe, on one CPU, misses stalls the others
    // felt: a streak it did not see says nothing of suspd then (the soak has not passed:
    // `host_too_busy` says why).
    let unexplained_streaks = long_streaks
        .iter()
        .filter(|s| s.host_stall_ms.is_none() && host_too_busy.is_none());
    for streak in unexplained_streaks {
        failures.push(format!(
            "{} overruns in a row at {:.1} s with no stall of the host (limit {OVERRUN_STREAK_LIMIT})",
            streak.overruns, streak.at_s
        ));
    }
    if faults.long_overrun_streaks_not_kept > 0 {
        failures.push(format!(
            "{} more streaks of overruns than suspd keeps",
            faults.long_overrun_streaks_not_kept
        ));
    }
    let host_stalled_share = stalls.record.stalled_share(spec.duration_s);
    SoakReport {
        seed: spec.seed,
        plan,
        counters,
        failsafe_entries: faults.failsafe_entries,
        failsafe_exits: faults.failsafe_exits,
        overruns: faults.overruns,
        longest_overrun_streak: faults.longest_overrun_streak,
        watchdog_trips_s: faults.watchdog_trips_s.clone(),
        long_streaks,
        host_stalls: stalls.record,
        host_stalled_share,
        rss,
        warm_up_s,
        suspd_rss_growth_kb,
        emulator_rss_growth_kb,
        failures,
        host_too_busy,
    }
}

/// Both processes' RSS over the soak, MB.
fn rss_plot(soak: &SoakReport) -> String {
    let t: Vec<f64> = soak.rss.iter().map(|s| s.t_s).collect();
    let mb = |kb: u64| kb as f64 / 1024.0;
    let suspd: Vec<f64> = soak.rss.iter().map(|s| mb(s.suspd_kb)).collect();
    let emulator: Vec<f64> = soak.rss.iter().map(|s| mb(s.emulator_kb)).collect();
    line_plot(
        &format!(
            "RSS during the soak (seed {}, {} faults)",
            soak.seed,
            soak.plan.faults.len()
        ),
        "time (s)",
        "resident set (MB)",
        &[
            Series {
                label: "suspd",
                x: &t,
                y: &suspd,
            },
            Series {
                label: "plant-emulator",
                x: &t,
                y: &emulator,
            },
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_is_its_seeds_and_its_faults_never_overlap_and_leave_quiet_road_at_both_ends() {
        assert_eq!(plan(60.0, 7), plan(60.0, 7));
        assert_ne!(plan(60.0, 7), plan(60.0, 8));
        for seed in 0..50 {
            let p = plan(600.0, seed);
            assert!(p.faults.len() >= 100, "{seed}: {} faults", p.faults.len());
            let mut end: Option<f64> = None;
            for f in &p.faults {
                let parsed: plant_emulator::wire_faults::WireFault =
                    f.parse().unwrap_or_else(|e| panic!("{f}: {e}"));
                let number = |text: &str| -> f64 { text.parse().unwrap() };
                let at = number(f.split('@').nth(1).unwrap().split('+').next().unwrap());
                let length = number(f.split('+').nth(1).unwrap().split(':').next().unwrap());
                assert!(at >= QUIET_S, "{f}");
                if let Some(end) = end {
                    assert!(at >= end + GAP_S.0 - 0.01, "{f} after {end}");
                }
                let ends = at + length;
                end = Some(ends);
                assert!(ends <= 600.0 - QUIET_S, "{f}");
                assert_eq!(parsed.to_string().split('@').next(), Some(kind_of(f)));
            }
            let kinds: std::collections::BTreeSet<&str> =
                p.faults.iter().map(|f| kind_of(f)).collect();
            assert_eq!(kinds.len(), KINDS.len(), "{seed}: {kinds:?}");
        }
    }

    #[test]
    fn a_long_streak_is_the_hosts_only_when_a_stall_falls_in_it_or_the_period_before() {
        use crate::host_stalls::Stall;
        let ms = 1_000_000;
        let stalls = Stalls {
            record: StallRecord {
                cpus: vec![1],
                fifo_priority: Some(90),
                wake_ups: 1000,
                stalls: vec![
                    Stall {
                        cpu: 1,
                        due_ns: 100 * ms,
                        woke_ns: 106 * ms,
                    },
                    Stall {
                        cpu: 1,
                        due_ns: 497 * ms,
                        woke_ns: 499 * ms,
                    },
                ],
            },
            started_ns: 0,
        };
        let streak = |began: u64, ended: u64, overruns: u64| OverrunStreak {
            began_ns: began * ms,
            ended_ns: ended * ms,
            overruns,
        };
        let verdicts = attribute(
            &[
                streak(104, 112, 4),
                streak(200, 210, 5),
                streak(300, 306, OVERRUN_STREAK_LIMIT),
                streak(500, 508, 3),
            ],
            &stalls,
        );
        let found: Vec<(u64, u64, Option<f64>)> = verdicts
            .iter()
            .map(|v| ((v.at_s * 1e3).round() as u64, v.overruns, v.host_stall_ms))
            .collect();
        // At the limit: not judged. 500 ms: the stall ended 1 ms before, within a period.
        assert_eq!(
            found,
            [(104, 4, Some(6.0)), (200, 5, None), (500, 3, Some(2.0))]
        );
    }

    #[test]
    fn every_kind_of_the_schedule_lands_in_a_counter() {
        for (kind, _) in KINDS {
            let (counter, share, _) = counted_as(kind);
            assert!(!counter.is_empty() && (0.0..=1.0).contains(&share));
        }
        assert_eq!(counted_as("bad-crc").0, "BadCrc");
        assert_eq!(counted_as("burst").0, "SensorTimeout");
    }
}
