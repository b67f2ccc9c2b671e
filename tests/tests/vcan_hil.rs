//! suspd and plant-emulator on a real vcan0 (through tests/vcan-harness): `hil run` in
//! lockstep byte-identical to the in-process loop, a real-time run that completes with its
//! overruns reported, and sensor faults injected with can-utils' `cansend`.

#![cfg(target_os = "linux")]
#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::path::{Path, PathBuf};

use canbus::SocketCanTransport;
use hil::compare::Bench;
use hil::hil_run::{choose_bus, run, sibling_binaries, HilRun};
use plant_emulator::road::RoadSpec;
use suspd::laws::LawName;

#[path = "util/sensor_faults.rs"]
mod sensor_faults;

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

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn cansend_sensor_faults_are_counted_by_kind_and_stale_sensors_mean_failsafe_until_a_good_run() {
    let mut chassis = SocketCanTransport::open("vcan0").unwrap();
    let mut daemon = sensor_faults::start_suspd("vcan0", "anfsmc");
    sensor_faults::run(&mut chassis, &mut |_, id, data| {
        let hex: String = data.iter().map(|b| format!("{b:02X}")).collect();
        let frame = format!("{id:03X}#{hex}");
        let status = std::process::Command::new("cansend")
            .args(["vcan0", &frame])
            .status()
            .expect("cansend (can-utils)");
        assert!(status.success(), "cansend vcan0 {frame}");
    });
    unsafe { libc::kill(daemon.id() as libc::pid_t, libc::SIGTERM) };
    assert!(daemon.wait().unwrap().success());
}
