//! `latency.md`: the latency report as tables a reader compares at a glance.

use std::fmt::Write as _;

use suspd::runtime::stats::Percentiles;

use crate::latency::{LatencyReport, Stage};

fn row(out: &mut String, stage: &str, figure: &str, p: &Option<Percentiles>) {
    if let Some(p) = p {
        let _ = writeln!(
            out,
            "| {stage} | {figure} | {} | {:.1} | {:.1} | {:.1} | {:.1} |",
            p.count, p.p50_us, p.p99_us, p.p999_us, p.max_us
        );
    }
}

fn stage_rows(out: &mut String, name: &str, s: &Stage) {
    row(out, name, "wake-up", &s.wake_up);
    row(out, name, "compute", &s.compute);
    row(out, name, "sensor-to-actuator", &s.sensor_to_actuator);
    row(out, name, "round trip", &s.round_trip);
}

fn or_none(v: Option<f64>, unit: &str) -> String {
    v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.2}{unit}"))
}

/// The report as Markdown.
pub fn markdown(r: &LatencyReport) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Latency: cyclictest, echo peer and suspd\n");
    let _ = writeln!(
        out,
        "{} ({} CPUs), kernel {}; bus: {}; {} Hz; {} s a stage, the stages taking turns in {} slices of {:.2} s; load: {:?}; {} priority {} (emulator {}); pinned to CPU {}.\n",
        r.machine.cpu,
        r.machine.cpus,
        r.machine.kernel,
        r.bus,
        r.rate_hz,
        r.duration_s,
        r.slicing.slices,
        r.slicing.slice_s,
        r.load,
        r.policy,
        r.priority.map_or_else(|| "-".into(), |p| p.to_string()),
        r.emulator_priority.map_or_else(|| "-".into(), |p| p.to_string()),
        r.cpu.map_or_else(|| "none".into(), |c| c.to_string()),
    );
    let _ = writeln!(
        out,
        "| stage | figure | count | p50 µs | p99 µs | p99.9 µs | max µs |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    let s = &r.stages;
    stage_rows(&mut out, "cyclictest", &s.cyclictest);
    stage_rows(&mut out, "echo", &s.echo);
    stage_rows(&mut out, "suspd_triggered", &s.suspd_triggered);
    stage_rows(&mut out, "suspd_fixed", &s.suspd_fixed);
    let _ = writeln!(
        out,
        "\n- wake-up p99, suspd_fixed over cyclictest: {}",
        or_none(r.ratios.wake_up_p99_suspd_over_cyclictest, "×")
    );
    let _ = writeln!(
        out,
        "- sensor-to-actuator p99, suspd_triggered minus echo: {}",
        or_none(r.differences.sensor_to_actuator_p99_us, " µs")
    );
    let _ = writeln!(
        out,
        "- round-trip p99, suspd_triggered minus echo: {}",
        or_none(r.differences.round_trip_p99_us, " µs")
    );
    let _ = writeln!(
        out,
        "- suspd_fixed runs each cycle {:.3} of a period after its set (daemon.sensor_wait).",
        r.suspd_fixed_sensor_wait
    );
    let _ = writeln!(out, "\n| suspd stage | overruns | failsafe entries | watchdog trips | receive p50/p99 µs | law p50/p99 µs | encode p50/p99 µs | send p50/p99 µs | peak RSS MB | allocations/cycle |");
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|");
    for (name, run) in &r.suspd {
        let c = &run.compute_split;
        let pair = |p: &Percentiles| format!("{:.1} / {:.1}", p.p50_us, p.p99_us);
        let _ = writeln!(
            out,
            "| {name} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            run.overruns,
            run.failsafe_entries,
            run.watchdog_trips_s.len(),
            pair(&c.receive),
            pair(&c.law),
            pair(&c.encode),
            pair(&c.send),
            run.memory
                .peak_rss_bytes
                .map_or_else(|| "n/a".into(), |b| format!("{:.1}", b as f64 / 1e6)),
            run.memory
                .allocations_per_cycle
                .map_or_else(|| "n/a".into(), |a| format!("{a}")),
        );
    }
    let _ = writeln!(out, "\nClocks: {}.", r.clocks);
    out
}
