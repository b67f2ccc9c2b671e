//! `hil run` on a real vcan0 (through tests/vcan-harness): lockstep byte-identical to the
//! in-process loop, and a real-time run that completes with its overruns reported.

#![cfg(target_os = "linux")]
#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::path::{Path, PathBuf};

use hil::compare::Bench;
use hil::hil_run::{choose_bus, run, sibling_binaries, HilRun};
use plant_emulator::road::RoadSpec;
use suspd::laws::LawName;

fn spec(name: &str, lockstep: bool, duration: f64) -> HilRun {
    let out: PathBuf = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&out);
    HilRun {
        controller: "anfsmc".into(),
        road: "paper-bumps".into(),
        speed: 20.0,
        seed: 1,
        duration: Some(duration),
        lockstep,
        bus: Some("vcan0".into()),
        out,
        bin_dir: sibling_binaries().unwrap(),
    }
}

fn in_process(duration: f64) -> serde_json::Value {
    let bench = Bench::new(RoadSpec::PaperBumps, 20.0, 1, Some(duration));
    serde_json::to_value(
        hil::lockstep::run(&bench.spec(LawName::Anfsmc), |_| {})
            .unwrap()
            .metrics,
    )
    .unwrap()
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn lockstep_on_vcan0_matches_the_in_process_loop_byte_for_byte() {
    let report = run(
        &spec("vcan-lockstep", true, 6.0),
        choose_bus(Some("vcan0")).unwrap(),
        |_| {},
    )
    .unwrap();
    assert_eq!(report["bus"], "SocketCAN vcan0");
    assert_eq!(
        serde_json::to_string(&report["metrics"]).unwrap(),
        serde_json::to_string(&in_process(6.0)).unwrap()
    );
    // SocketCAN gives kernel RX timestamps: the sensor-to-actuator figure exists.
    assert!(
        report["latency"]["sensor_to_actuator"]["count"]
            .as_u64()
            .unwrap()
            > 2000
    );
    eprintln!(
        "vcan0 lockstep latency: {}",
        report["latency"]["sensor_to_actuator"]
    );
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn real_time_on_vcan0_completes_with_a_report() {
    let report = run(
        &spec("vcan-realtime", false, 4.0),
        choose_bus(Some("vcan0")).unwrap(),
        |_| {},
    )
    .unwrap();
    let reference = in_process(4.0);
    let faults = &report["faults"];
    eprintln!(
        "vcan0 real time: overruns {}, failsafe entries {}, watchdog trips {}",
        faults["overruns"], faults["failsafe_entries"], faults["watchdog_trips_s"]
    );
    eprintln!("latency: {}", report["latency"]);
    for o in ["seat", "heave", "pitch", "roll"] {
        for k in ["rms_disp", "rms_acc"] {
            let (a, b) = (
                report["metrics"][o][k].as_f64().unwrap(),
                reference[o][k].as_f64().unwrap(),
            );
            eprintln!(
                "{o}.{k}: {:+.2} % against in-process",
                100.0 * (a / b - 1.0)
            );
            assert!(a.is_finite() && a > 0.0);
            // The VM's timing is not the machine's: hold the run to the in-process figures
            // only when it kept every deadline.
            if faults["failsafe_entries"] == 0 && faults["overruns"] == 0 {
                assert!((a / b - 1.0).abs() < 0.05, "{o}.{k}: {a} vs {b}");
            }
        }
    }
    assert!(faults["overruns"].is_number());
    assert_eq!(report["mode"], "real time");
    assert!(
        report["latency"]["sensor_to_actuator"]["count"]
            .as_u64()
            .unwrap()
            > 1000
    );
}
