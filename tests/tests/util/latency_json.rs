//! `hil latency`'s output checked for completeness, never for timing: every stage carries
//! the figures that apply to it, the ratios and differences are computed, the machine and
//! settings are named, and the Markdown and histograms are written.

use std::path::{Path, PathBuf};

use hil::hil_run::sibling_binaries;
use hil::realtime::RealtimePlan;

/// `hil latency`'s short form: 2 s a stage in two 1 s slices at `rate_hz` on `bus`, the
/// default real-time plan, into `out`; returns the checked JSON.
pub fn run_short_form(bus: &str, rate_hz: f64, out: PathBuf) -> serde_json::Value {
    let _ = std::fs::remove_dir_all(&out);
    let spec = hil::latency::LatencySpec {
        bus: Some(bus.into()),
        rate_hz,
        duration_s: 2.0,
        slice_s: 1.0,
        load: hil::load::Load::Off,
        out: out.clone(),
        realtime: RealtimePlan::where_permitted(),
        bin_dir: sibling_binaries().expect("binaries built"),
    };
    hil::latency::run(&spec, |line| eprintln!("{line}")).expect("hil latency runs");
    if let Ok(markdown) = std::fs::read_to_string(out.join("latency.md")) {
        eprintln!("{markdown}");
    }
    let json = check_latency_output(&out, rate_hz);
    assert_eq!(
        json["slicing"]["slices"].as_u64(),
        Some(2),
        "two 1 s slices"
    );
    json
}

fn figures(stage: &serde_json::Value, name: &str, figure: &str) {
    let f = &stage[figure];
    let number = |key: &str| {
        f[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{name}.{figure}.{key} missing: {f}"))
    };
    assert!(number("count") > 0.0, "{name}.{figure}: no samples");
    let (p50, p99, p999, max) = (
        number("p50_us"),
        number("p99_us"),
        number("p999_us"),
        number("max_us"),
    );
    assert!(
        p50 <= p99 && p99 <= p999 && p999 <= max,
        "{name}.{figure}: percentiles out of order: {f}"
    );
}

/// The sensor-to-actuator samples one slice of a stage wrote.
fn slice_count(dir: &Path, stage: &str) -> u64 {
    let file = if stage == "echo" {
        "echo.json"
    } else {
        "suspd.json"
    };
    let text = std::fs::read_to_string(dir.join(file))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join(file).display()));
    let json: serde_json::Value = serde_json::from_str(&text).expect("a slice's summary parses");
    json["sensor_to_actuator"]["count"]
        .as_u64()
        .unwrap_or_else(|| panic!("{}: no sensor_to_actuator.count", dir.display()))
}

/// Checks `dir/latency.json` and the files beside it; returns the JSON.
pub fn check_latency_output(dir: &Path, rate_hz: f64) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("latency.json")).expect("latency.json");
    let json: serde_json::Value = serde_json::from_str(&text).expect("latency.json parses");
    let stages = &json["stages"];
    let expected: [(&str, &[&str]); 4] = [
        ("cyclictest", &["wake_up"]),
        ("echo", &["sensor_to_actuator", "round_trip"]),
        (
            "suspd_triggered",
            &["compute", "sensor_to_actuator", "round_trip"],
        ),
        (
            "suspd_fixed",
            &["wake_up", "compute", "sensor_to_actuator", "round_trip"],
        ),
    ];
    for (stage, wanted) in expected {
        for figure in wanted {
            figures(&stages[stage], stage, figure);
        }
    }
    // Frame-triggered suspd has no timer to wake from, the echo peer neither.
    assert!(stages["suspd_triggered"].get("wake_up").is_none());
    assert!(stages["echo"].get("wake_up").is_none());
    assert!(json["ratios"]["wake_up_p99_suspd_over_cyclictest"].is_f64());
    assert!(json["differences"]["sensor_to_actuator_p99_us"].is_f64());
    assert!(json["differences"]["round_trip_p99_us"].is_f64());
    for key in ["cpu", "kernel"] {
        assert!(json["machine"][key].is_string(), "machine.{key}");
    }
    assert!(json["machine"]["cpus"].as_u64().unwrap_or(0) > 0);
    assert!(json["bus"].is_string());
    assert_eq!(json["rate_hz"].as_f64(), Some(rate_hz));
    let slices = json["slicing"]["slices"].as_u64().expect("slicing.slices");
    assert!(json["slicing"]["slice_s"].as_f64().is_some_and(|s| s > 0.0));
    // Each stage's slices merged: every slice's samples are in the stage's count.
    for stage in ["echo", "suspd_fixed"] {
        let in_slices: u64 = (1..=slices)
            .map(|k| slice_count(&dir.join(stage).join(k.to_string()), stage))
            .sum();
        assert_eq!(
            stages[stage]["sensor_to_actuator"]["count"].as_u64(),
            Some(in_slices),
            "{stage}: merged count against its {slices} slices"
        );
    }
    let policy = json["policy"].as_str().expect("policy");
    assert_eq!(
        policy == "SCHED_FIFO",
        json["priority"].is_u64(),
        "a priority exactly when SCHED_FIFO: {policy}, {}",
        json["priority"]
    );
    assert!(json["clocks"]
        .as_str()
        .is_some_and(|c| c.contains("CLOCK_MONOTONIC")));
    for stage in ["suspd_triggered", "suspd_fixed"] {
        let run = &json["suspd"][stage];
        for part in ["receive", "law", "encode", "send"] {
            figures(&run["compute_split"], stage, part);
        }
        assert!(run["memory"]["peak_rss_bytes"].is_u64(), "{stage}: {run}");
        assert!(
            run["memory"]["control_thread_allocations"].is_u64(),
            "{stage}: {run}"
        );
    }
    let markdown = std::fs::read_to_string(dir.join("latency.md")).expect("latency.md");
    assert!(markdown.contains("| suspd_fixed | wake-up |"), "{markdown}");
    for svg in [
        "cyclictest-wake-up.svg",
        "echo-sensor-to-actuator.svg",
        "suspd_triggered-sensor-to-actuator.svg",
        "suspd_fixed-wake-up.svg",
        "suspd_fixed-sensor-to-actuator.svg",
    ] {
        let text = std::fs::read_to_string(dir.join(svg)).unwrap_or_else(|e| panic!("{svg}: {e}"));
        assert!(text.starts_with("<svg") && text.contains("<rect"), "{svg}");
    }
    json
}
