//! suspd and plant-emulator as OS processes over CAN-over-UDP on loopback: lockstep equals
//! the in-process loop byte for byte, real time stays within 5 %, SIGTERM ends with a
//! zero-force command, bad configurations are one clear line.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use canbus::{Transport, UdpConfig, UdpTransport};
use hil::child::Reaped;
use hil::compare::Bench;
use hil::hil_run::{choose_bus, kill_term, run, sibling_binaries, HilRun};
use hil::realtime::RealtimePlan;
use plant_emulator::road::RoadSpec;
use suspd::config::Measurements;
use suspd::laws::LawName;
use suspension_dbc::{CmdMode, Message};

#[path = "util/flagged.rs"]
mod flagged;
use flagged::{assert_flagged_within_50_steps, estimate_statuses};
#[path = "util/foreign_frames.rs"]
mod foreign_frames;
#[path = "util/latency_json.rs"]
mod latency_json;
#[path = "util/restarts.rs"]
mod restarts;
#[path = "util/sensor_faults.rs"]
#[allow(dead_code)] // shared with `vcan_hil`, which also takes the link down and up
mod sensor_faults;
#[path = "util/unprivileged.rs"]
mod unprivileged;
use sensor_faults::start_suspd;

fn out_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `hil run`'s defaults: the SENSOR group through suspd's observer.
fn spec(name: &str, lockstep: bool, duration: Option<f64>) -> HilRun {
    HilRun {
        measurements: "sensor".into(),
        controller: "anfsmc-eq".into(),
        road: "paper-bumps".into(),
        speed: 20.0,
        seed: 1,
        duration,
        lockstep,
        frame_triggered: false,
        rate_hz: None,
        bus: Some("udp".into()),
        out: out_dir(name),
        bin_dir: sibling_binaries().unwrap(),
        realtime: RealtimePlan::where_permitted(),
        sensor_faults: Vec::new(),
        inject: Vec::new(),
        suspd_config: None,
        secoc: false,
    }
}

fn in_process(duration: Option<f64>, measurements: Measurements) -> serde_json::Value {
    let mut bench = Bench::new(RoadSpec::PaperBumps, 20.0, 1, duration).unwrap();
    bench.measurements = measurements;
    serde_json::to_value(
        hil::lockstep::run(&bench.spec(LawName::AnfsmcEq), |_| {})
            .unwrap()
            .metrics,
    )
    .unwrap()
}

/// The processes of these tests are timed: one test at a time, so they do not share the
/// two cores with each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

#[test]
fn a_sensor_path_drive_no_longer_than_the_filters_start_up_completes_unscored() {
    let _serial = serial();
    let spec = spec("run-short", true, Some(1.0));
    let report = run(&spec, choose_bus(Some("udp")).unwrap(), |_| {}).unwrap();
    assert!(report.estimation.is_none());
    assert!(spec.out.join("estimates.csv").exists());
    assert!(spec.out.join("report.json").exists());
}

#[test]
fn lockstep_between_processes_matches_the_in_process_loop_byte_for_byte() {
    let _serial = serial();
    let mut spec = spec("run-lockstep", true, None);
    spec.measurements = "state".into();
    let report =
        serde_json::to_value(run(&spec, choose_bus(Some("udp")).unwrap(), |_| {}).unwrap())
            .unwrap();
    assert_eq!(report["mode"], "lockstep");
    assert!(report["bus"].as_str().unwrap().contains("UDP"));
    let ours = serde_json::to_string(&report["metrics"]).unwrap();
    let reference = serde_json::to_string(&in_process(None, Measurements::State)).unwrap();
    assert_eq!(ours, reference);
    assert_eq!(report["faults"]["failsafe_entries"], 0);
    for file in ["report.json", "can.log", "states.csv", "metrics.json"] {
        assert!(spec.out.join(file).exists(), "{file}");
    }
    // The CAN log is candump -L: "(seconds.micros) iface ID#DATA".
    let log = std::fs::read_to_string(spec.out.join("can.log")).unwrap();
    let first = log.lines().next().unwrap();
    assert!(
        first.starts_with('(') && first.contains(") udp0 200#"),
        "{first}"
    );
}

#[test]
fn lockstep_on_the_sensor_path_between_processes_matches_the_in_process_loop_byte_for_byte() {
    // The emulator's sensors (noise on, seeded) and suspd's observer, as two processes over
    // UDP and in one: the same readings, estimates and commands to the last bit.
    let _serial = serial();
    let spec = spec("run-lockstep-sensor", true, Some(6.0));
    let report =
        serde_json::to_value(run(&spec, choose_bus(Some("udp")).unwrap(), |_| {}).unwrap())
            .unwrap();
    let reference = in_process(Some(6.0), Measurements::Sensor);
    assert_eq!(
        serde_json::to_string(&report["metrics"]).unwrap(),
        serde_json::to_string(&reference).unwrap()
    );
    assert_eq!(report["faults"]["failsafe_entries"], 0);
    // The SENSOR group was on the wire, not STATE, and the vehicle speed (0x220) with it.
    let log = std::fs::read_to_string(spec.out.join("can.log")).unwrap();
    assert!(log.contains(" udp0 210#") && !log.contains(" udp0 200#"));
    assert!(log.contains(" udp0 220#"));
    // And it is not the full-state run: the observer's estimate is not the state.
    assert_ne!(
        serde_json::to_string(&report["metrics"]).unwrap(),
        serde_json::to_string(&in_process(Some(6.0), Measurements::State)).unwrap()
    );
    // The estimate log is whole, and every scored cycle of the car found its set's row.
    let e = &report["estimation"];
    eprintln!("estimation: {e}");
    assert_eq!(e["dropped"], 0, "{e}");
    assert!(e["rows"].as_u64().unwrap() >= 3000, "{e}");
    assert_eq!(e["scored_cycles"], 2000, "{e}");
    assert_eq!(pitch_rate_error_by_offset(&spec.out).0, 0);
}

/// The offset (in steps, -3..=3) at which the logged pitch-rate estimates best match the
/// car's, with the RMS errors at each: 0 when each row carries the step of its set.
fn pitch_rate_error_by_offset(dir: &Path) -> (i64, Vec<f64>) {
    let truth = plant_emulator::states_csv::read(&dir.join("states.csv")).unwrap();
    let truth: std::collections::BTreeMap<i64, f64> = truth
        .iter()
        .map(|r| ((r.t / 0.002).round() as i64, r.pitch_rate))
        .collect();
    let mut reader = csv::Reader::from_path(dir.join("estimates.csv")).unwrap();
    let headers = reader.headers().unwrap().clone();
    let column = |name: &str| headers.iter().position(|h| h == name).unwrap();
    let (step, pitch_rate) = (column("step"), column("pitch_rate"));
    let estimates: Vec<(i64, f64)> = reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            (r[step].parse().unwrap(), r[pitch_rate].parse().unwrap())
        })
        .filter(|(k, _)| (1000..2990).contains(k))
        .collect();
    let errors: Vec<f64> = (-3..=3)
        .map(|offset| {
            let sq: f64 = estimates
                .iter()
                .map(|(k, x)| (x - truth[&(k + offset)]).powi(2))
                .sum();
            (sq / estimates.len() as f64).sqrt()
        })
        .collect();
    eprintln!("pitch-rate RMS error at offsets -3..=3: {errors:?}");
    let best = (0..errors.len())
        .min_by(|&a, &b| errors[a].total_cmp(&errors[b]))
        .unwrap();
    (best as i64 - 3, errors)
}

/// The eight RMS figures of a run beside the in-process run's, printed: (name, ours, theirs).
fn against_in_process(
    metrics: &serde_json::Value,
    reference: &serde_json::Value,
) -> Vec<(String, f64, f64)> {
    let mut figures = Vec::new();
    for o in ["seat", "heave", "pitch", "roll"] {
        for k in ["rms_disp", "rms_acc"] {
            let (a, b) = (
                metrics[o][k].as_f64().unwrap(),
                reference[o][k].as_f64().unwrap(),
            );
            eprintln!(
                "{o}.{k}: {a:.6} vs {b:.6} ({:+.2} %)",
                100.0 * (a / b - 1.0)
            );
            figures.push((format!("{o}.{k}"), a, b));
        }
    }
    figures
}

#[test]
fn real_time_between_processes_has_at_most_one_failsafe_and_without_one_stays_within_5_percent() {
    let _serial = serial();
    let spec = spec("run-realtime", false, Some(6.0));
    let report =
        serde_json::to_value(run(&spec, choose_bus(Some("udp")).unwrap(), |_| {}).unwrap())
            .unwrap();
    // From the emulator's start (arming included) to both processes stopped.
    let wall = report["wall_seconds"].as_f64().unwrap();
    assert!(
        (6.0..8.0).contains(&wall),
        "a 6 s road takes 6 s of wall time, took {wall:.2} s"
    );
    let reference = in_process(Some(6.0), Measurements::Sensor);
    let m = &report["metrics"];
    // Both processes run at SCHED_FIFO where permitted. A failsafe on the road means suspd
    // had no valid set for three cycles (6 ms): one host stall of that length in a 6 s run
    // happens on a shared machine, a second means the real-time path is broken, so the
    // bound is one. A failsafe withholds commands for at least 25 cycles, so a run with one
    // is not the in-process run: the 5 % holds for the runs without.
    let failsafe = report["faults"]["failsafe_entries"].as_u64().unwrap();
    eprintln!("{}", report["realtime"]);
    // Each process states the priority it got: the plan's, where the machine permits it.
    assert_eq!(
        report["realtime"]["suspd_priority"],
        serde_json::json!(spec.realtime.suspd_priority)
    );
    assert_eq!(
        report["realtime"]["emulator_priority"],
        serde_json::json!(spec.realtime.emulator_priority)
    );
    eprintln!("faults: {}", report["faults"]);
    // The whole control thread, not only the core, allocates nothing in its loop (a
    // failsafe entry's law reset included).
    assert_eq!(
        report["memory"]["control_thread_allocations"], 0,
        "{}",
        report["memory"]
    );
    assert!(
        failsafe <= 1,
        "{failsafe} failsafe entries on the road: {}",
        report["faults"]
    );
    // A whole-VM stall of over 20 ms trips the car's actuator watchdog without a failsafe,
    // sometimes several times within a second: one such episode is allowed too, and a run
    // with one is not held to 5 % either.
    let trips = watchdog_trips(&report);
    assert!(
        stall_episodes(&trips) <= 1,
        "actuator-watchdog trips in more than one episode: {}",
        report["faults"]
    );
    for (figure, a, b) in against_in_process(m, &reference) {
        assert!(a.is_finite() && a > 0.0);
        if failsafe == 0 && trips.is_empty() {
            assert!(
                (a / b - 1.0).abs() < 0.05,
                "{figure}: {a} vs in-process {b}"
            );
        }
    }
    eprintln!("latency: {}", report["latency"]);
}

#[test]
fn sets_in_pairs_keep_suspd_in_control_within_5_percent() {
    // A bridge delivering the sets two at once from the road's start: every other cycle has
    // none, and the next takes both.
    bursty_run_stays_in_control("run-bursty-pairs", "burst@0:2", None);
}

#[test]
fn sets_5_ms_late_every_50_ms_keep_suspd_in_control_within_5_percent_with_5_cycles_to_failsafe() {
    // In order, as a bridge delays them: the set due at k+1 comes 5 ms late with the two
    // behind it, so cycles k+1..k+3 (each 150 us after its set was due) have none. Three
    // cycles without a set is what the default calls silence. A fourth would be enough on
    // a quiet machine, but leaves the late sets 1.15 ms to arrive: host stalls of 1-3 ms
    // (about one a second here) put several runs in five at 2-6 failsafe entries. A fifth
    // leaves them a period more.
    let dir = out_dir("bridged-config");
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("bridged.toml");
    std::fs::write(&config, "[daemon]\nsensor_timeout_cycles = 5\n").unwrap();
    bursty_run_stays_in_control("run-bursty-late", "delay@0:5:50", Some(config));
}

/// A 6 s real-time run over UDP with one wire fault from the road's start: at most one
/// failsafe entry, and every figure within 5 % of the in-process run.
fn bursty_run_stays_in_control(name: &str, fault: &str, suspd_config: Option<PathBuf>) {
    let _serial = serial();
    let reference = in_process(Some(6.0), Measurements::Sensor);
    let report = on_a_quiet_host(fault, || {
        let run_spec = HilRun {
            inject: vec![fault.into()],
            suspd_config: suspd_config.clone(),
            ..spec(name, false, Some(6.0))
        };
        serde_json::to_value(run(&run_spec, choose_bus(Some("udp")).unwrap(), |_| {}).unwrap())
            .unwrap()
    });
    let failsafe = report["faults"]["failsafe_entries"].as_u64().unwrap();
    let worst = against_in_process(&report["metrics"], &reference)
        .iter()
        .fold(0.0f64, |w, (_, a, b)| w.max((a / b - 1.0).abs()));
    eprintln!(
        "{fault}: failsafe {failsafe}, worst figure {:+.2} % off, faults {}",
        100.0 * worst,
        report["faults"]["rejected_by_kind"]
    );
    assert!(failsafe <= 1, "{fault}: {failsafe} failsafe entries");
    assert!(
        worst < 0.05,
        "{fault}: {:.1} % off the in-process run",
        100.0 * worst
    );
}

/// A real-time run on a host quiet enough for its timing to say something of suspd
/// ([`hil::quiet_host`]). CI saw two bursty runs in a row with 385 and 388 overruns in 3,000
/// cycles while stalls of 7-13 % came and went; both run here with 0-4.
fn on_a_quiet_host<T>(what: &str, attempt: impl FnMut() -> T) -> T {
    hil::quiet_host::on_a_quiet_host(what, &RealtimePlan::where_permitted(), attempt)
}

/// The estimate log's rows from `first_step` on: (step, status).
/// A real-time run of 2.5 s over UDP with one wire fault; the report.
fn run_with_injected(name: &str, fault: &str) -> serde_json::Value {
    let run_spec = HilRun {
        inject: vec![fault.into()],
        ..spec(&format!("inject-{name}"), false, Some(2.5))
    };
    let report =
        serde_json::to_value(run(&run_spec, choose_bus(Some("udp")).unwrap(), |_| {}).unwrap())
            .unwrap();
    assert_eq!(report["faults"]["injected"][0], fault);
    eprintln!(
        "{fault}: counted {}, failsafe entries {}",
        report["faults"]["rejected_by_kind"], report["faults"]["failsafe_entries"]
    );
    report
}

fn counted(report: &serde_json::Value, kind: &str) -> u64 {
    report["faults"]["rejected_by_kind"][kind].as_u64().unwrap()
}

/// No estimate of a set the fault spoilt (from step `spoilt_from`, 500 a second of road)
/// took that set in, so no command came from one: the filter predicts through the first two, then
/// waits (failsafe, zero force, no row) for a whole valid set. The log ran before the fault
/// and takes sets again after it, so the window is not empty by accident.
fn no_estimate_took_a_spoilt_set(name: &str, report: &serde_json::Value, spoilt_from: u64) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("inject-{name}"));
    // The fault starts at step 500 (t = 1 s); the emulator says how many sets it touched.
    let touched = report["faults"]["injected_affected"][0].as_u64().unwrap();
    let (first, last) = (spoilt_from, 500 + touched - 1);
    let spoilt = first..=last;
    let rows = estimate_statuses(&dir, first - 50);
    let updated = |range: &dyn Fn(u64) -> bool| {
        rows.iter()
            .filter(|(k, s)| range(*k) && s == "updated")
            .count()
    };
    let (before, inside, after) = (
        updated(&|k| k < first),
        updated(&|k| spoilt.contains(&k)),
        updated(&|k| k > last),
    );
    eprintln!("{name}: sets taken: {before} in the 50 before, {inside} spoilt, {after} after");
    assert!(before >= 45 && after >= 100, "{name}: the log did not run");
    assert_eq!(inside, 0, "{name}: estimates that took a spoilt set");
}

#[test]
fn each_wire_fault_injected_over_udp_is_counted_as_its_kind() {
    let _serial = serial();
    // 0.1 s from t = 1 s: 50 sets at 500 Hz, each with its first frame spoilt.
    let fifty = 49..=51;
    for (kind, counted_as) in [
        ("bad-crc", "BadCrc"),
        ("wrong-length", "BadLength"),
        ("out-of-range", "OutOfRange"),
    ] {
        let report = run_with_injected(kind, &format!("{kind}@1+0.1"));
        let n = counted(&report, counted_as);
        assert!(fifty.contains(&n), "{kind}: {counted_as} {n}");
        no_estimate_took_a_spoilt_set(kind, &report, 500);
        // The 100 ms gap is a failsafe and its recovery run, not a flagged sensor (the
        // timing is `sensor_path`'s test, in lockstep).
        assert_eq!(counted(&report, "SensorFlagged"), 0, "{kind}");
    }
    // A counter that stops: every frame after the first repeats it.
    let report = run_with_injected("stuck-counter", "stuck-counter@1+0.1");
    let n = counted(&report, "CounterRepeat");
    assert!((45..=51).contains(&n), "stuck-counter: CounterRepeat {n}");
    // The first frame of the interval is still in sequence; the rest repeat its counter.
    no_estimate_took_a_spoilt_set("stuck-counter", &report, 501);
    // Each frame of 50 sets twice: the copies repeat their counters.
    let report = run_with_injected("duplicate", "duplicate@1+0.1");
    let n = counted(&report, "CounterRepeat");
    assert!((190..=204).contains(&n), "duplicate: CounterRepeat {n}");
    let report = run_with_injected("counter-jump", "counter-jump@1");
    assert!(counted(&report, "CounterJump") >= 1);
    // 0.5 s of a 7,400 frame/s flood of an unknown id.
    let report = run_with_injected("flood", "flood@1+0.5");
    let n = counted(&report, "UnknownId");
    assert!((3600..=3800).contains(&n), "flood: UnknownId {n}");
    // A frame of the set missing for 0.1 s: the observer bridges two cycles, then the
    // sets are incomplete, then failsafe.
    let report = run_with_injected("drop", "drop@1+0.1:2");
    assert!(counted(&report, "SensorTimeout") >= 40);
    no_estimate_took_a_spoilt_set("drop", &report, 500);
    assert!(report["faults"]["failsafe_entries"].as_u64().unwrap() >= 1);
}

#[test]
fn sensor_faults_injected_in_a_real_time_run_over_udp_are_flagged_within_100_ms() {
    let _serial = serial();
    // Faults the observer isolates within 100 ms on a rough road (see the README's sweep):
    // a sensor of each kind stuck, a 50 % gain ride height, 10 σ bias steps on a ride
    // height, the seat deflection and the seat accelerometer, from t = 3 s of iso8608:C.
    // On the default car no sensor can be left out, so the flag means failsafe: the
    // estimate log's first unobservable row.
    for (name, fault) in [
        ("stuck", "ride_fr:stuck@3"),
        ("hub-stuck", "hub_rl:stuck@3"),
        ("body-accel-stuck", "body_accel:stuck@3"),
        ("gyro-stuck", "pitch_rate:stuck@3"),
        ("seat-accel-stuck", "seat_accel:stuck@3"),
        ("seat-deflection-stuck", "seat_deflection:stuck@3"),
        ("gain", "ride_fr:gain@3"),
        ("ride-bias", "ride_rl:bias@3"),
        ("bias", "seat_deflection:bias@3"),
        ("seat-accel-bias", "seat_accel:bias@3"),
    ] {
        let run_spec = HilRun {
            road: "iso8608:C".into(),
            controller: "anfsmc-eq-fixed".into(),
            sensor_faults: vec![fault.into()],
            ..spec(&format!("run-fault-{name}"), false, Some(4.0))
        };
        let report =
            serde_json::to_value(run(&run_spec, choose_bus(Some("udp")).unwrap(), |_| {}).unwrap())
                .unwrap();
        assert_flagged_within_50_steps(&report, &run_spec.out, fault, 1500);
    }
}

#[test]
fn sigterm_sends_a_zero_force_command_and_exits_within_100_ms() {
    let _serial = serial();
    let (daemon_bus, peer_bus, _) = choose_bus(Some("udp")).unwrap();
    let canbus::BusSpec::Udp(peer) = peer_bus.parse().unwrap() else {
        panic!()
    };
    let mut chassis = UdpTransport::open(UdpConfig::new(peer.local, peer.peer)).unwrap();
    let mut daemon = start_suspd(&daemon_bus, "lqr");
    // Drive it active with a heaved body for 200 ms.
    let mut states = plant_emulator::frames::StateEncoder::new();
    let mut x = [0.0; 16];
    x[plant_emulator::model::HEAVE] = 0.05;
    for _ in 0..100 {
        for f in states.encode(&x) {
            chassis.send(&f).unwrap();
        }
        std::thread::sleep(Duration::from_millis(2));
        while chassis.recv_timeout(Duration::ZERO).unwrap().is_some() {}
    }
    let signalled = Instant::now();
    kill_term(&daemon);
    let mut last_corner_forces = None;
    let status = loop {
        while let Some(r) = chassis.recv_timeout(Duration::from_millis(1)).unwrap() {
            let f = r.frame().unwrap();
            if let Ok(Message::SuspCmdCorners(c)) = Message::from_frame(f) {
                assert_eq!(c.cmd_mode_value(), Some(CmdMode::Force));
                last_corner_forces = Some([
                    c.cmd_force_fl(),
                    c.cmd_force_fr(),
                    c.cmd_force_rl(),
                    c.cmd_force_rr(),
                ]);
            }
        }
        if let Some(status) = daemon.try_wait().unwrap() {
            break status;
        }
        assert!(
            signalled.elapsed() < Duration::from_secs(2),
            "suspd did not exit"
        );
    };
    let took = signalled.elapsed();
    while let Some(r) = chassis.recv_timeout(Duration::from_millis(20)).unwrap() {
        let f = r.frame().unwrap();
        if let Ok(Message::SuspCmdCorners(c)) = Message::from_frame(f) {
            last_corner_forces = Some([
                c.cmd_force_fl(),
                c.cmd_force_fr(),
                c.cmd_force_rl(),
                c.cmd_force_rr(),
            ]);
        }
    }
    eprintln!("exit {status} {took:?} after SIGTERM");
    assert!(status.success());
    assert!(
        took < Duration::from_millis(100),
        "exited {took:?} after SIGTERM"
    );
    assert_eq!(
        last_corner_forces,
        Some([Some(0.0); 4]),
        "the last command is zero force"
    );
}

#[test]
fn bad_configurations_are_one_clear_line_and_a_failure() {
    let _serial = serial();
    let dir = out_dir("bad-configs");
    std::fs::create_dir_all(&dir).unwrap();
    let suspd = sibling_binaries().unwrap().join("suspd");
    let file = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "--config".into(),
                file("unknown.toml", "[daemon]\nbuss = \"vcan0\"\n"),
            ],
            "unknown field `buss`",
        ),
        (
            vec![
                "--config".into(),
                file("rate.toml", "[daemon]\ncontrol_rate_hz = -500.0\n"),
            ],
            "daemon.control_rate_hz = -500",
        ),
        (
            vec!["--config".into(), "/nonexistent/suspd.toml".into()],
            "cannot read config /nonexistent/suspd.toml",
        ),
        (
            vec!["--controller".into(), "fuzzy".into(), "--check".into()],
            "daemon.controller = fuzzy: unknown controller",
        ),
        (
            vec![
                "--config".into(),
                file("cpu.toml", "[realtime]\ncpu = 5000\n"),
                "--check".into(),
            ],
            "realtime.cpu = 5000: not a CPU this process may run on",
        ),
        (
            vec![
                "--config".into(),
                file("cpu-run.toml", "[realtime]\ncpu = 5000\n"),
                "--bus".into(),
                "udp:127.0.0.1:0,127.0.0.1:9".into(),
            ],
            "realtime.cpu = 5000",
        ),
        (
            vec![
                "--config".into(),
                file("priority.toml", "[realtime]\npriority = 120\n"),
                "--check".into(),
            ],
            "realtime.priority = 120",
        ),
        (
            vec![
                "--config".into(),
                file("log.toml", "[log]\nformat = \"xml\"\n"),
                "--check".into(),
            ],
            "log.format = xml",
        ),
        (vec!["--bus".into(), "vcan9".into()], "vcan9"),
        (
            vec!["--bus".into(), "udp:nowhere".into(), "--check".into()],
            "daemon.bus",
        ),
        (
            vec![
                "--config".into(),
                file("vehicle.toml", "[vehicle]\nbody_mass = 0.0\n"),
            ],
            "vehicle.body_mass",
        ),
        (
            vec![
                "--measurements".into(),
                "state".into(),
                "--estimate-log".into(),
                dir.join("estimates.csv").to_str().unwrap().into(),
                "--check".into(),
            ],
            "--estimate-log: the STATE group has no estimate",
        ),
        (
            vec![
                "--estimate-log".into(),
                "/nonexistent/estimates.csv".into(),
                "--bus".into(),
                "udp:127.0.0.1:0,127.0.0.1:9".into(),
            ],
            "--estimate-log /nonexistent/estimates.csv",
        ),
    ];
    for (args, needle) in cases {
        let out = Command::new(&suspd).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(
            err.trim().lines().count(),
            1,
            "{args:?}: one line, got {err}"
        );
        assert!(!err.contains("panicked"));
    }
}

#[test]
fn a_killed_emulator_leaves_whole_lines_and_a_restarted_one_is_taken_back_within_100_ms_and_the_recovery_run(
) {
    let _serial = serial();
    restarts::killed_emulator_is_taken_back_after_a_restart(&restarts::Bench {
        bus: "udp",
        rate_hz: 500.0,
        dir: &out_dir("emulator-restart"),
        other_trip_episodes: 0,
        taken_back_within: Duration::from_millis(100),
    });
}

#[test]
fn sigkill_trips_the_emulators_watchdog_and_a_restarted_suspd_takes_control_again() {
    let _serial = serial();
    // A host stall of suspd over 20 ms trips the watchdog besides the kill, seen about once
    // in 20 runs here: one such episode is allowed.
    restarts::killed_suspd_trips_the_watchdog_and_a_restarted_one_takes_control(&restarts::Bench {
        bus: "udp",
        rate_hz: 500.0,
        dir: &out_dir("sigkill"),
        other_trip_episodes: 1,
        taken_back_within: Duration::from_millis(100),
    });
}

/// suspd on a fresh UDP pair, the test as the chassis on the other end; SIGTERM after.
fn with_suspd_over_udp(scenario: impl FnOnce(&mut UdpTransport)) {
    with_law_over_udp("anfsmc", scenario)
}

fn with_law_over_udp(law: &str, scenario: impl FnOnce(&mut UdpTransport)) {
    with_suspd_args_over_udp(law, &[], scenario)
}

/// suspd with more arguments on a fresh UDP pair, the test as the chassis; SIGTERM after.
fn with_suspd_args_over_udp(law: &str, extra: &[&str], scenario: impl FnOnce(&mut UdpTransport)) {
    let _serial = serial();
    let (daemon_bus, peer_bus, _) = choose_bus(Some("udp")).unwrap();
    let canbus::BusSpec::Udp(peer) = peer_bus.parse().unwrap() else {
        panic!("{peer_bus} is not a UDP bus")
    };
    let mut chassis = UdpTransport::open(UdpConfig::new(peer.local, peer.peer)).unwrap();
    let extra: Vec<String> = extra.iter().map(|a| a.to_string()).collect();
    let mut daemon = sensor_faults::start_suspd_with(&daemon_bus, law, &extra, Stdio::null());
    scenario(&mut chassis);
    kill_term(&daemon);
    assert!(daemon.wait().unwrap().success());
}

#[test]
fn injected_sensor_faults_are_counted_by_kind() {
    with_suspd_over_udp(|chassis| {
        sensor_faults::rejected_frames_are_counted_by_kind(chassis, &mut |bus, id, data| {
            bus.send(&canbus::CanFrame::new(canbus::CanId::Standard(id), data).unwrap())
                .unwrap();
        })
    });
}

#[test]
fn no_valid_sensor_set_for_three_cycles_means_failsafe() {
    with_suspd_over_udp(|chassis| sensor_faults::silence_means_failsafe(chassis));
}

#[test]
fn frame_triggered_silence_means_failsafe_on_suspds_own_clock() {
    with_suspd_args_over_udp("anfsmc", &["--frame-triggered"], |chassis| {
        sensor_faults::frame_triggered_silence_means_failsafe_on_suspds_own_clock(chassis)
    });
}

#[test]
fn failsafe_returns_to_active_only_after_a_run_of_good_cycles() {
    with_suspd_over_udp(|chassis| {
        sensor_faults::active_again_only_after_a_run_of_good_cycles(chassis)
    });
}

#[test]
fn an_emulator_publishing_the_sensor_group_gets_a_clear_warning_not_control() {
    let _serial = serial();
    let bins = sibling_binaries().unwrap();
    let (daemon_bus, emulator_bus, _) = choose_bus(Some("udp")).unwrap();
    // suspd told to read the STATE group (its default is the SENSOR group).
    let mut daemon = sensor_faults::start_suspd_logging_to(&daemon_bus, "anfsmc", Stdio::piped());
    let emulator = Command::new(bins.join("plant-emulator"))
        .args(["run", "--bus", &emulator_bus, "--measurements", "sensor"])
        .args(["--road", "step:0.05:0.1", "--duration", "0.5"])
        .output()
        .unwrap();
    assert!(emulator.status.success());
    let summary: serde_json::Value = serde_json::from_slice(&emulator.stdout).unwrap();
    // suspd never took control: it waited for STATE sets and commanded zero force.
    assert_eq!(summary["metrics"]["force_peak"], 0.0, "{summary}");
    kill_term(&daemon);
    let out = daemon.wait_with_output().unwrap();
    assert!(out.status.success());
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        log.contains("SENSOR-group frames on the bus: this suspd reads the STATE group"),
        "{log}"
    );
    assert_eq!(
        log.matches("SENSOR-group frames").count(),
        1,
        "warned once: {log}"
    );
}

#[test]
fn suspd_by_default_reads_the_sensor_group_and_warns_once_of_state_frames() {
    let _serial = serial();
    let bins = sibling_binaries().unwrap();
    let (daemon_bus, emulator_bus, _) = choose_bus(Some("udp")).unwrap();
    // No --measurements and no config file: the default.
    let mut daemon = Reaped::new(
        Command::new(bins.join("suspd"))
            .args(["--bus", &daemon_bus, "--controller", "anfsmc"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut ready = String::new();
    let stdout = daemon.stdout.take().unwrap();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut ready).unwrap();
    assert_eq!(ready.trim(), "ready");
    let emulator = Command::new(bins.join("plant-emulator"))
        .args(["run", "--bus", &emulator_bus, "--measurements", "state"])
        .args(["--road", "step:0.05:0.1", "--duration", "0.5"])
        .output()
        .unwrap();
    assert!(emulator.status.success());
    let summary: serde_json::Value = serde_json::from_slice(&emulator.stdout).unwrap();
    assert_eq!(summary["metrics"]["force_peak"], 0.0, "{summary}");
    kill_term(&daemon);
    let out = daemon.wait_with_output().unwrap();
    assert!(out.status.success());
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        log.contains("STATE-group frames on the bus: this suspd reads the SENSOR group"),
        "{log}"
    );
    assert_eq!(
        log.matches("STATE-group frames").count(),
        1,
        "warned once: {log}"
    );
}

#[test]
fn hil_run_into_a_pipe_prints_at_most_one_progress_line_per_tenth() {
    let _serial = serial();
    let dir = out_dir("progress-pipe");
    let out = Command::new(sibling_binaries().unwrap().join("hil"))
        .args(["run", "--bus", "udp", "--duration", "3", "--out"])
        .arg(&dir)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains('\r'), "redraws in a pipe: {err:?}");
    let progress: Vec<&str> = err.lines().filter(|l| l.contains(" s of 3 s")).collect();
    assert!(
        (2..=11).contains(&progress.len()),
        "{} progress lines: {err}",
        progress.len()
    );
    let tenths: Vec<u32> = progress
        .iter()
        .map(|l| l.trim_start().split(' ').next().unwrap().parse().unwrap())
        .collect();
    assert!(tenths.windows(2).all(|w| w[0] < w[1]), "{tenths:?}");
}

#[test]
fn aliased_29_bit_and_remote_frames_over_udp_are_unknown_and_never_make_suspd_active() {
    with_suspd_over_udp(|chassis| {
        foreign_frames::aliases_alone_are_unknown_and_never_make_suspd_active(chassis)
    });
}

#[test]
fn aliased_frames_over_udp_never_displace_genuine_ones() {
    with_law_over_udp("lqr", |chassis| {
        foreign_frames::aliases_never_displace_genuine_frames(chassis)
    });
}

#[test]
fn error_frames_over_udp_are_counted_by_class_and_bus_off_means_failsafe() {
    with_suspd_over_udp(|chassis| {
        foreign_frames::error_frames_are_counted_by_class_and_bus_off_means_failsafe(chassis)
    });
}

#[test]
fn the_receive_and_control_threads_run_at_the_configured_fifo_priority() {
    let _serial = serial();
    let dir = out_dir("fifo");
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("rt.toml");
    std::fs::write(&config, "[realtime]\npriority = 10\n").unwrap();
    let (daemon_bus, _, _) = choose_bus(Some("udp")).unwrap();
    let mut daemon = Reaped::new(
        Command::new(sibling_binaries().unwrap().join("suspd"))
            .args(["--bus", &daemon_bus, "--config"])
            .arg(&config)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut ready = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(daemon.stdout.take().unwrap()),
        &mut ready,
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let threads = unprivileged::thread_policies(daemon.id());
    kill_term(&daemon);
    let out = daemon.wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    eprintln!("{threads:?}\n{log}");
    const SCHED_FIFO: u32 = 1;
    let policy = |name: &str| {
        threads
            .iter()
            .find(|t| t.0 == name)
            .map(|t| (t.1, t.2))
            .unwrap_or_else(|| panic!("no thread {name}: {threads:?}"))
    };
    if log.contains("SCHED_FIFO priority 10 not set") {
        // Not permitted here (no CAP_SYS_NICE): both threads say so and run on.
        assert!(
            log.contains("receive thread: SCHED_FIFO priority 11 not set"),
            "{log}"
        );
    } else {
        assert_eq!(policy("suspd"), (SCHED_FIFO, 10), "control thread");
        // One above, so a set that has arrived is queued before the cycle looks.
        assert_eq!(policy("suspd-rx"), (SCHED_FIFO, 11), "receive thread");
    }
    assert_eq!(policy("suspd-telemetry").0, 0, "telemetry stays ordinary");
}

#[test]
fn as_nobody_with_the_units_capabilities_suspd_runs_at_sched_fifo_over_udp_and_without_cap_sys_nice_warns(
) {
    let _serial = serial();
    let (daemon_bus, _, _) = choose_bus(Some("udp")).unwrap();
    unprivileged::with_the_units_capabilities_fifo_and_without_sys_nice_a_warning(&daemon_bus, &[]);
}

#[test]
fn under_a_cpu_hog_at_real_time_priority_the_demo_has_at_most_one_failsafe_and_few_late_sets_and_undisturbed_stays_within_1_percent_in_acceleration_2_in_displacement(
) {
    let _serial = serial();
    let spec = spec("run-under-load", false, None);
    assert!(
        spec.realtime.suspd_priority.is_some(),
        "this test needs SCHED_FIFO (root or CAP_SYS_NICE): {}",
        spec.realtime.note
    );
    let report = on_a_quiet_host("the demo under a CPU hog", || {
        let spec = self::spec("run-under-load", false, None);
        std::fs::create_dir_all(&spec.out).unwrap();
        let _hog = hil::load::CpuHog::start(hil::load::Load::Cpu, &spec.out).unwrap();
        serde_json::to_value(run(&spec, choose_bus(Some("udp")).unwrap(), |_| {}).unwrap()).unwrap()
    });
    let reference = in_process(None, Measurements::Sensor);
    // With every hot thread at SCHED_FIFO and car and controller on one CPU, the hog
    // (default scheduler) cannot delay the loop: without real time the same run logs 23-65
    // failsafe entries and 255-576 cycles without a fresh set, with it 0 and 0-2 (26-132
    // while suspd's receive thread shared the control thread's priority: after a stall the
    // control thread, woken first, ran before the set was queued).
    // What is left is this VM's host holding the whole VM back: stretches of a few ms make
    // skipped cycles (the probe beside the run shows them), stalls over 20 ms trip the car's
    // actuator watchdog (both processes stand still, so suspd sees no gap), and one stall
    // episode can trip it several times within a second (nine trips 100 ms apart were
    // seen). The bounds: one failsafe entry, late sets on at most 0.5 % of the cycles, two
    // episodes of watchdog trips.
    // The figures: a run with no failsafe, trip or skipped cycle is the in-process run to
    // 1 % in acceleration and 2 % in displacement; one with skipped cycles but neither
    // failsafe nor trip to 3 % (ten skipped cycles moved pitch 1.1 %); a trip zeroes the
    // forces for a while and is not compared. Displacement gets the wider bound because a
    // cycle on a late set steps the observer's slow road estimate, which displacement RMS
    // reads: over 32 runs 5-67 late sets moved seat displacement -1.42 % to +0.31 %, with
    // no link to how many, while no acceleration moved more than 0.17 %.
    let faults = &report["faults"];
    eprintln!("faults under load: {faults}");
    eprintln!("latency under load: {}", report["latency"]["wake_up"]);
    let failsafe = faults["failsafe_entries"].as_u64().unwrap();
    let overruns = faults["overruns"].as_u64().unwrap();
    let late = faults["rejected_by_kind"]["SensorTimeout"]
        .as_u64()
        .unwrap();
    let cycles = report["latency"]["wake_up"]["count"].as_u64().unwrap();
    let trips = watchdog_trips(&report);
    let episodes = stall_episodes(&trips);
    assert!(failsafe <= 1, "{failsafe} failsafe entries under load");
    assert!(
        late * 200 <= cycles,
        "{late} of {cycles} cycles without a fresh set under load"
    );
    assert!(
        episodes <= 2,
        "{episodes} episodes of actuator-watchdog trips under load: {trips:?}"
    );
    let bound = |k: &str| match (failsafe, trips.is_empty(), overruns, k) {
        (0, true, 0, "rms_acc") => Some(0.01),
        (0, true, 0, _) => Some(0.02),
        (0, true, _, _) => Some(0.03),
        _ => None,
    };
    for o in ["seat", "heave", "pitch", "roll"] {
        for k in ["rms_disp", "rms_acc"] {
            let (a, b) = (
                report["metrics"][o][k].as_f64().unwrap(),
                reference[o][k].as_f64().unwrap(),
            );
            eprintln!("{o}.{k}: {:+.3} % under load", 100.0 * (a / b - 1.0));
            assert!(a.is_finite() && a > 0.0);
            if let Some(bound) = bound(k) {
                assert!(
                    (a / b - 1.0).abs() < bound,
                    "{o}.{k}: {a} vs in-process {b}"
                );
            }
        }
    }
}

#[test]
fn a_60_s_soak_over_udp_counts_every_injected_fault_with_no_panic_memory_growth_or_run_of_overruns()
{
    let _serial = serial();
    // The host's stalls come and go on a shared machine (0.3-0.7 % of a run standalone,
    // 4.5-24 % at times, with steal time to match). Every soak must pass suspd's checks;
    // one whose host stalled past the limit runs again (`hil::quiet_host`).
    let mut attempt = 0;
    hil::quiet_host::until_the_host_is_quiet("the 60 s soak", || {
        attempt += 1;
        let soak = soak_of_60_s(&out_dir(&format!("soak-{attempt}")));
        assert!(soak.failures.is_empty(), "{:#?}", soak.failures);
        let busy = soak.host_too_busy.clone();
        (soak, busy)
    });
}

/// A 60 s soak over UDP with its figures printed, checked for the parts every soak has.
fn soak_of_60_s(out: &Path) -> hil::soak::SoakReport {
    let spec = hil::soak::SoakSpec {
        duration_s: 60.0,
        seed: 1,
        controller: "anfsmc-eq".into(),
        bus: Some("udp".into()),
        out: out.to_path_buf(),
        bin_dir: sibling_binaries().unwrap(),
        realtime: RealtimePlan::where_permitted(),
    };
    let soak = hil::soak::soak(&spec, |_| {}).unwrap();
    eprintln!(
        "{} faults on {} at {} m/s; failsafe {} entries, {} exits; overruns {} (at most {} in a row); trips {:?}",
        soak.plan.faults.len(),
        soak.plan.road,
        soak.plan.speed,
        soak.failsafe_entries,
        soak.failsafe_exits,
        soak.overruns,
        soak.longest_overrun_streak,
        soak.watchdog_trips_s
    );
    eprintln!(
        "host stalls over 1 ms: {} ({:.3} % of the run, longest {:.1} ms); streaks over the limit: {:?}",
        soak.host_stalls.stalls.len(),
        soak.host_stalled_share * 100.0,
        soak.host_stalls.longest_ns() as f64 * 1e-6,
        soak.long_streaks
    );
    for c in &soak.counters {
        eprintln!(
            "{}: counted {} (at least {}) for {:?}",
            c.counter, c.counted, c.least, c.faults
        );
    }
    eprintln!(
        "RSS growth after {} s: suspd {} kB, emulator {} kB",
        soak.warm_up_s, soak.suspd_rss_growth_kb, soak.emulator_rss_growth_kb
    );
    assert!(soak.plan.faults.len() >= 10, "{:?}", soak.plan.faults);
    assert!(soak.rss.len() >= 55, "{} RSS samples", soak.rss.len());
    soak
}

/// When the car's actuator watchdog tripped, seconds into the road.
fn watchdog_trips(report: &serde_json::Value) -> Vec<f64> {
    report["faults"]["watchdog_trips_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect()
}

/// Watchdog trips under 0.5 s apart are one stall episode of the host.
fn stall_episodes(trips: &[f64]) -> usize {
    trips
        .iter()
        .zip(std::iter::once(&f64::NEG_INFINITY).chain(trips))
        .filter(|(t, previous)| **t - **previous >= 0.5)
        .count()
}

#[test]
fn hil_latency_over_udp_writes_every_figure_of_every_stage() {
    let _serial = serial();
    let json = latency_json::run_short_form("udp", 500.0, out_dir("latency-udp"));
    assert!(
        json["bus"].as_str().unwrap().contains("UDP"),
        "{}",
        json["bus"]
    );
}
