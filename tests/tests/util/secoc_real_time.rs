//! `hil run --secoc` in real time against the same run without SecOC, on any bus: the eight
//! RMS figures within 1 %, of each figure or of passive's on the same road (`Scale`). A run
//! with a failsafe entry or an actuator-watchdog trip is disturbed. It met the host's stall,
//! not SecOC, when the host stalled beside it longer than the watchdog's timeout less a
//! cycle: such a pair is run again, as many times as the caller allows
//! ([`unless_the_host_explains`]); a pair disturbed without one fails. A trip before the road's first bump is no disturbance: the
//! car is at rest on a level road and the force it cuts is zero.

use hil::hil_run::{run, HilRun};
use hil::quiet_host::unless_the_host_explains;
use hil::realtime::RealtimePlan;
use hil::report::Report;

/// s: the paper road is level until its first bump.
const AT_REST_UNTIL_S: f64 = 1.0;

/// What the 1 % is of.
#[derive(Debug, Clone, Copy)]
#[allow(dead_code)] // `secoc` and `vcan_hil` each hold their pair to one scale
pub enum Scale {
    /// The figure without SecOC.
    Figure,
    /// Passive's figure on the same road, in-process: a point of Table I's reduction. Where
    /// two runs without SecOC differ by more than 1 % of a small figure (a seat held nearly
    /// still, timed by an emulated VM), this is what SecOC can be held to.
    Passive,
}

/// Runs the pair from `spec` (its `secoc` and `out` set per run) on `bus`, at most `attempts`
/// pairs while the host disturbs them, and asserts the 1 % of `scale`.
pub fn secoc_within_1_percent_of_plain(spec: &HilRun, bus: &str, scale: Scale, attempts: usize) {
    let pair = |attempt: usize| {
        let run_one = |secoc: bool| {
            let name = format!("secoc-rt-{}-{attempt}", if secoc { "on" } else { "off" });
            let out = spec.out.join(name);
            let _ = std::fs::remove_dir_all(&out);
            let this = HilRun {
                secoc,
                out,
                ..spec.clone()
            };
            run(&this, hil::hil_run::choose_bus(Some(bus)).unwrap(), |_| {}).unwrap()
        };
        (run_one(false), run_one(true))
    };
    let disturbed = |r: &Report| {
        r.faults.failsafe_entries > 0
            || r.faults
                .watchdog_trips_s
                .iter()
                .any(|t| *t >= AT_REST_UNTIL_S)
    };
    // A stall longer than the watchdog's timeout less a cycle holds one command past it.
    let period = 1.0 / spec.rate_hz.unwrap_or(500.0);
    let timeout = plant_emulator::params::CarParams::default()
        .actuator
        .watchdog_timeout;
    let budget = std::time::Duration::from_secs_f64((timeout - period).max(0.0));
    let mut attempt = 0;
    let (plain, secoc) = unless_the_host_explains(
        "a pair with and without SecOC",
        &RealtimePlan::where_permitted(),
        budget,
        attempts,
        || {
            attempt += 1;
            let (plain, secoc) = pair(attempt);
            let summary = format!(
                "pair {attempt}: overruns {} / {}, failsafe {} / {}, watchdog trips {:?} / {:?}",
                plain.faults.overruns,
                secoc.faults.overruns,
                plain.faults.failsafe_entries,
                secoc.faults.failsafe_entries,
                plain.faults.watchdog_trips_s,
                secoc.faults.watchdog_trips_s
            );
            eprintln!("{summary}");
            let off = (disturbed(&plain) || disturbed(&secoc)).then_some(summary);
            ((plain, secoc), off)
        },
    );
    let (a, b) = (
        serde_json::to_value(secoc.metrics).unwrap(),
        serde_json::to_value(plain.metrics).unwrap(),
    );
    let passive = serde_json::to_value(passive_metrics(spec)).unwrap();
    for o in ["seat", "heave", "pitch", "roll"] {
        for k in ["rms_disp", "rms_acc"] {
            let (with, without) = (a[o][k].as_f64().unwrap(), b[o][k].as_f64().unwrap());
            let passive = passive[o][k].as_f64().unwrap();
            let of = match scale {
                Scale::Figure => without,
                Scale::Passive => passive,
            };
            let off = (with - without) / of;
            eprintln!(
                "{o}.{k}: {with:.6} with SecOC, {without:.6} without ({:+.3} % of it, \
                 {:+.3} % of passive's {passive:.6})",
                100.0 * (with / without - 1.0),
                100.0 * (with - without) / passive
            );
            assert!(
                off.abs() < 0.01,
                "{o}.{k}: {:+.3} % of {scale:?}",
                100.0 * off
            );
        }
    }
    let verdicts = secoc.faults.secoc.clone().unwrap();
    let seconds = spec.duration.expect("the pair's length");
    let cycles = seconds * spec.rate_hz.unwrap_or(500.0);
    // No authentic command refused: none forged, stale or plain. (A sync response to a
    // request the actuators have since replaced is refused as a replay; commands before
    // their window as unsynchronised, and arming waits for the window.)
    for kind in ["bad_mac", "stale_freshness", "unauthenticated"] {
        assert_eq!(verdicts[kind], 0, "{kind}: {verdicts:?}");
    }
    assert!(verdicts["replay"] <= 5, "{verdicts:?}");
    // Every cycle suspd keeps sends one command, all taken (an overrun skips one cycle or
    // more: on a host stalled 18 %, 171 overruns and 2,861 accepted in 3,000 cycles).
    let kept = cycles - secoc.faults.overruns as f64;
    assert!(
        verdicts["accepted"] as f64 >= 0.9 * kept,
        "{verdicts:?} in {cycles} cycles, {} overruns",
        secoc.faults.overruns
    );
    assert!(plain.faults.secoc.is_none());
}

/// Passive on the pair's road, car and rate, in lockstep in-process.
fn passive_metrics(spec: &HilRun) -> plant_emulator::metrics::Metrics {
    let road = spec.road.parse().expect("the pair's road");
    let mut bench = hil::lockstep::Bench::new(road, spec.speed, spec.seed, spec.duration)
        .expect("the pair's road length");
    bench.control_rate_hz = spec.rate_hz.unwrap_or(bench.control_rate_hz);
    hil::lockstep::run(&bench.spec(suspd::laws::LawName::Passive), |_| {})
        .expect("passive in-process")
        .metrics
}
