//! suspd and plant-emulator on a real vcan0 (through tests/vcan-harness): `hil run` in
//! lockstep byte-identical to the in-process loop, a real-time run that completes with its
//! overruns reported, and sensor faults injected with can-utils' `cansend`.

#![cfg(target_os = "linux")]
#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use canbus::SocketCanTransport;
use hil::child::Reaped;
use hil::compare::Bench;
use hil::hil_run::{choose_bus, kill_term, run, sibling_binaries, wait_with_limit, HilRun};
use hil::realtime::RealtimePlan;
use plant_emulator::road::RoadSpec;
use suspd::config::Measurements;
use suspd::laws::LawName;

#[path = "util/can_receivers.rs"]
mod can_receivers;
#[path = "util/flagged.rs"]
mod flagged;
#[path = "util/foreign_frames.rs"]
mod foreign_frames;
#[path = "util/latency_json.rs"]
mod latency_json;
#[path = "util/relay.rs"]
mod relay;
#[path = "util/restarts.rs"]
mod restarts;
#[path = "util/secoc_real_time.rs"]
mod secoc_real_time;
#[path = "util/sensor_faults.rs"]
#[allow(dead_code)] // shared with `processes`, which starts suspd every way it offers
mod sensor_faults;
#[path = "util/unprivileged.rs"]
mod unprivileged;

/// suspd's rate in the VM's real-time tests: the emulated (TCG) VM runs some 25 times
/// slower than the host, and a 500 Hz suspd there overran most cycles.
const VM_REAL_TIME_RATE_HZ: f64 = 100.0;

/// The SecOC gateway test's rate and length in the VM: 20,000 commands and more (97.7 % of
/// the cycles had one in a 20 s run; 10,000 reordered commands take 20,000).
const SECOC_GATEWAY_RATE_HZ: f64 = 100.0;
const SECOC_GATEWAY_SECONDS: f64 = 215.0;

/// The release build's suspd and plant-emulator (`cargo build --release --bins`, which
/// tests/run-all runs before the vcan suites), for the VM's comparisons in real time: the
/// emulated (TCG) VM runs a debug cycle many times slower, and its timing is what two real
/// time runs differ by (SecOC against plain at 100 Hz, 24 s: debug 0.15 and 0.83 % apart in
/// two pairs, release 0.06-0.48 % in three).
fn release_binaries() -> PathBuf {
    let release = sibling_binaries().unwrap().with_file_name("release");
    for name in ["suspd", "plant-emulator"] {
        assert!(
            release.join(name).exists(),
            "no {name} in {}: cargo build --release --bins",
            release.display()
        );
    }
    release
}

fn spec(name: &str, lockstep: bool, duration: f64) -> HilRun {
    let out: PathBuf = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&out);
    HilRun {
        measurements: "state".into(),
        controller: "anfsmc-eq".into(),
        road: "paper-bumps".into(),
        speed: 20.0,
        seed: 1,
        duration: Some(duration),
        lockstep,
        frame_triggered: false,
        rate_hz: None,
        bus: Some("vcan0".into()),
        out,
        bin_dir: sibling_binaries().unwrap(),
        realtime: RealtimePlan::where_permitted(),
        sensor_faults: Vec::new(),
        inject: Vec::new(),
        suspd_config: None,
        secoc: false,
    }
}

fn in_process(
    duration: f64,
    control_rate_hz: f64,
    measurements: Measurements,
) -> serde_json::Value {
    let mut bench = Bench::new(RoadSpec::PaperBumps, 20.0, 1, Some(duration)).unwrap();
    bench.control_rate_hz = control_rate_hz;
    bench.measurements = measurements;
    serde_json::to_value(
        hil::lockstep::run(&bench.spec(LawName::AnfsmcEq), |_| {})
            .unwrap()
            .metrics,
    )
    .unwrap()
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn lockstep_on_vcan0_matches_the_in_process_loop_byte_for_byte() {
    let report = serde_json::to_value(
        run(
            &spec("vcan-lockstep", true, 6.0),
            choose_bus(Some("vcan0")).unwrap(),
            |_| {},
        )
        .unwrap(),
    )
    .unwrap();
    assert_eq!(report["bus"], "SocketCAN vcan0");
    assert_eq!(
        serde_json::to_string(&report["metrics"]).unwrap(),
        serde_json::to_string(&in_process(6.0, 500.0, Measurements::State)).unwrap()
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
fn lockstep_on_the_sensor_path_on_vcan0_matches_the_in_process_loop_byte_for_byte() {
    // The default path: the emulator's sensors (noise on, seeded) and suspd's observer, as
    // two processes on vcan0 and in one: the same readings, estimates and commands.
    let sensor = HilRun {
        measurements: "sensor".into(),
        ..spec("vcan-lockstep-sensor", true, 6.0)
    };
    let report =
        serde_json::to_value(run(&sensor, choose_bus(Some("vcan0")).unwrap(), |_| {}).unwrap())
            .unwrap();
    assert_eq!(report["bus"], "SocketCAN vcan0");
    assert_eq!(
        serde_json::to_string(&report["metrics"]).unwrap(),
        serde_json::to_string(&in_process(6.0, 500.0, Measurements::Sensor)).unwrap()
    );
    assert_eq!(report["faults"]["failsafe_entries"], 0);
    // The SENSOR group was on the wire, not STATE.
    let log = std::fs::read_to_string(sensor.out.join("can.log")).unwrap();
    assert!(log.contains(" vcan0 210#") && !log.contains(" vcan0 200#"));
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn hil_run_secoc_in_real_time_on_vcan0_is_within_1_percent_of_passive_of_the_run_without_it() {
    // The paper road's first two bumps (6 s: heave, pitch and roll, as over UDP in `secoc`)
    // at the VM's rate, from the release binaries, on the STATE path (from the full state
    // what differs between two runs is SecOC). A pair of whole roads met a host stall long
    // enough to trip the watchdog in more than half the runs here: 6 s leaves a pair a
    // quarter of that exposure. Skyhook holds the seat's acceleration 92 %
    // below passive's; what is left differed by up to 2.8 % between two runs without SecOC
    // in the VM at 100 Hz (semi-active's, 29 % below, by 1.3 %), so each difference is held
    // to 1 % of passive's figure: a point of Table I's reduction.
    let spec = HilRun {
        rate_hz: Some(VM_REAL_TIME_RATE_HZ),
        bin_dir: release_binaries(),
        controller: "skyhook".into(),
        ..spec("vcan-secoc-real-time", false, 6.0)
    };
    // The machine's hypervisor takes 10-45 % of its CPU while the VM runs (steal time in
    // /proc/stat): one pair in two, or runs of several, met a stall past the watchdog. Each
    // disturbed pair must carry its stall, so the host may have up to eight 6 s pairs.
    secoc_real_time::secoc_within_1_percent_of_plain(
        &spec,
        "vcan0",
        secoc_real_time::Scale::Passive,
        8,
    );
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn a_stuck_hub_accelerometer_on_vcan0_is_flagged_within_100_ms() {
    // In lockstep (the car's own time at 500 Hz, which the VM cannot keep in real time): the
    // emulator's sensors on the wire, the fault from t = 3 s of iso8608:C, suspd's observer.
    let fault = "hub_rl:stuck@3";
    let run_spec = HilRun {
        measurements: "sensor".into(),
        road: "iso8608:C".into(),
        controller: "anfsmc-eq-fixed".into(),
        sensor_faults: vec![fault.into()],
        ..spec("vcan-sensor-fault", true, 4.0)
    };
    let report =
        serde_json::to_value(run(&run_spec, choose_bus(Some("vcan0")).unwrap(), |_| {}).unwrap())
            .unwrap();
    assert_eq!(report["bus"], "SocketCAN vcan0");
    flagged::assert_flagged_within_50_steps(&report, &run_spec.out, fault, 1500);
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn measurement_real_time_on_vcan0_in_the_vm() {
    // A measurement, not a pass: the harness VM is emulated (TCG) on a shared host. Stalls
    // of the whole VM of 6 ms and more leave about a third of its runs with a failsafe on
    // the road, and a run without one still overran 363 of 1861 cycles and was 9 % off, so
    // neither a bound on failsafe entries nor the 5 % holds there (both are held over UDP
    // in `processes`). It asserts that the run completes with a whole report, and prints
    // the figures. At 100 Hz: at 500 Hz the emulator's arming (5 ACTIVE heartbeats in a
    // row) was at the mercy of those stalls too.
    let realtime = HilRun {
        rate_hz: Some(VM_REAL_TIME_RATE_HZ),
        ..spec("vcan-realtime", false, 4.0)
    };
    let report =
        serde_json::to_value(run(&realtime, choose_bus(Some("vcan0")).unwrap(), |_| {}).unwrap())
            .unwrap();
    let reference = in_process(4.0, VM_REAL_TIME_RATE_HZ, Measurements::State);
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
            assert!(a.is_finite() && a > 0.0, "{o}.{k}: {a}");
        }
    }
    assert!(faults["overruns"].is_number());
    assert_eq!(report["mode"], "real time");
    // How many cycles had a fresh set is timing too (a slow VM run overran 724 of 2000 and
    // measured 946): the figure must exist and, one sample per command written after a
    // fresh set, be at most one per control cycle (a run measured 2003 in 2200 cycles, the
    // lead-in before the road included).
    let latency = &report["latency"];
    let measured = latency["sensor_to_actuator"]["count"].as_u64().unwrap();
    let cycles = latency["compute"]["count"].as_u64().unwrap();
    assert!(
        (1..=cycles).contains(&measured),
        "{measured} sensor-to-actuator samples in {cycles} cycles"
    );
}

/// suspd on vcan0, the test as the chassis on its own socket; SIGTERM after.
fn with_suspd_on_vcan0(scenario: impl FnOnce(&mut SocketCanTransport)) {
    with_law_on_vcan0("anfsmc", scenario)
}

/// suspd at 100 Hz: the emulated VM stalls for 6 ms and more (three 500 Hz periods, a
/// sensor timeout) often enough that at 500 Hz a run of 25 good cycles sometimes never came
/// within the tests' 5 s. What these tests check (faults by kind, silence, recovery, foreign
/// frames) is the same at any rate; at 500 Hz they run over UDP on the host (`processes`).
fn with_law_on_vcan0(law: &str, scenario: impl FnOnce(&mut SocketCanTransport)) {
    let rate = ["--rate".to_string(), VM_REAL_TIME_RATE_HZ.to_string()];
    let daemon = sensor_faults::start_suspd_with("vcan0", law, &rate, Stdio::null());
    with_daemon_on_vcan0(daemon, scenario)
}

/// The chassis socket opened after the daemon is ready; the daemon stopped cleanly after.
fn with_daemon_on_vcan0(mut daemon: Reaped, scenario: impl FnOnce(&mut SocketCanTransport)) {
    let mut chassis = SocketCanTransport::open("vcan0").unwrap();
    scenario(&mut chassis);
    kill_term(&daemon);
    assert!(daemon.wait().unwrap().success());
}

fn set_vcan0(up: bool) {
    let state = if up { "up" } else { "down" };
    let status = std::process::Command::new("ip")
        .args(["link", "set", "vcan0", state])
        .status()
        .expect("ip (iproute2 or busybox)");
    assert!(status.success(), "ip link set vcan0 {state}");
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn vcan0_down_for_a_second_is_one_outage_in_the_log_and_no_counter_jump_when_it_returns() {
    let log = Path::new(env!("CARGO_TARGET_TMPDIR")).join("vcan-link-down-suspd.log");
    let rate = ["--rate".to_string(), VM_REAL_TIME_RATE_HZ.to_string()];
    let daemon = sensor_faults::start_suspd_with(
        "vcan0",
        "anfsmc",
        &rate,
        Stdio::from(std::fs::File::create(&log).unwrap()),
    );
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        with_daemon_on_vcan0(daemon, |chassis| {
            sensor_faults::link_down_and_up(
                chassis,
                &mut |up, _| set_vcan0(up),
                Duration::from_secs(1),
                false,
            );
        })
    }));
    // Up again whatever happened, for the tests after this one.
    restore_vcan0();
    result.unwrap();
    let text = std::fs::read_to_string(&log).unwrap();
    let lines = |what: &str| text.lines().filter(|l| l.contains(what)).count();
    eprintln!("{text}");
    assert_eq!(lines("bus send failing"), 1, "{text}");
    assert_eq!(lines("bus send working again"), 1, "{text}");
    assert!(lines("ERROR") <= 2, "errors: one per way at most\n{text}");
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn vcan0_deleted_and_recreated_mid_run_is_one_outage_and_suspd_binds_to_the_new_one() {
    let log = Path::new(env!("CARGO_TARGET_TMPDIR")).join("vcan-recreated-suspd.log");
    let rate = ["--rate".to_string(), VM_REAL_TIME_RATE_HZ.to_string()];
    let daemon = sensor_faults::start_suspd_with(
        "vcan0",
        "anfsmc",
        &rate,
        Stdio::from(std::fs::File::create(&log).unwrap()),
    );
    let mut recreate = |up: bool, chassis: &mut dyn canbus::Transport| {
        if up {
            ip(&["link", "add", "dev", "vcan0", "type", "vcan"]);
            // As the harness makes it: CAN FD frames too.
            ip(&["link", "set", "vcan0", "mtu", "72"]);
            chassis.rebind().unwrap();
            set_vcan0(true);
        } else {
            ip(&["link", "del", "vcan0"]);
        }
    };
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        with_daemon_on_vcan0(daemon, |chassis| {
            sensor_faults::link_down_and_up(chassis, &mut recreate, Duration::from_secs(1), true);
        })
    }));
    restore_vcan0();
    result.unwrap();
    let text = std::fs::read_to_string(&log).unwrap();
    let lines = |what: &str| text.lines().filter(|l| l.contains(what)).count();
    eprintln!("{text}");
    assert_eq!(lines("bound to it again"), 1, "{text}");
    assert_eq!(lines("bus send failing"), 1, "{text}");
    assert_eq!(lines("bus send working again"), 1, "{text}");
    assert!(lines("ERROR") <= 2, "errors: one per way at most\n{text}");
}

/// A fresh directory for a test's files.
fn out_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn a_killed_emulator_on_vcan0_leaves_whole_lines_and_a_restarted_one_is_taken_back() {
    restarts::killed_emulator_is_taken_back_after_a_restart(&restarts::Bench {
        bus: "vcan0",
        rate_hz: VM_REAL_TIME_RATE_HZ,
        dir: &out_dir("vcan-emulator-restart"),
        other_trip_episodes: 0,
        // At 100 Hz a set 3-5 ms late (the VM's sets came 13-15 ms apart several times a
        // second) is a cycle without one when suspd's cycle falls just after the set's time,
        // and starts the recovery run again: 17-110 ms past it were measured, so 20 cycles.
        taken_back_within: Duration::from_millis(200),
    });
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn a_killed_suspd_on_vcan0_trips_the_watchdog_and_a_restarted_one_takes_control() {
    // At 100 Hz two commands fit in the 20 ms timeout: a stall of the VM past 10 ms trips
    // it besides the kill. In 9 runs: a trip at the road's first cycles in 4, one at the
    // restarted suspd's first commands in 1, never more than two in a run.
    restarts::killed_suspd_trips_the_watchdog_and_a_restarted_one_takes_control(&restarts::Bench {
        bus: "vcan0",
        rate_hz: VM_REAL_TIME_RATE_HZ,
        dir: &out_dir("vcan-sigkill"),
        other_trip_episodes: 2,
        taken_back_within: Duration::from_millis(200),
    });
}

fn ip(args: &[&str]) {
    let status = std::process::Command::new("ip")
        .args(args)
        .status()
        .expect("ip (iproute2 or busybox)");
    assert!(status.success(), "ip {}", args.join(" "));
}

/// vcan0 there and up, whatever a test left.
fn restore_vcan0() {
    if !Path::new("/sys/class/net/vcan0").exists() {
        ip(&["link", "add", "dev", "vcan0", "type", "vcan"]);
        // As the harness makes it: CAN FD frames too.
        ip(&["link", "set", "vcan0", "mtu", "72"]);
    }
    set_vcan0(true);
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn suspd_on_a_down_vcan0_exits_with_one_line_and_with_wait_for_bus_waits_for_it() {
    let result = std::panic::catch_unwind(|| {
        let suspd = sibling_binaries().unwrap().join("suspd");
        set_vcan0(false);
        let refused = std::process::Command::new(&suspd)
            .args(["--bus", "vcan0", "--measurements", "state"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&refused.stderr);
        assert_eq!(refused.status.code(), Some(1), "{stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(stderr.contains("vcan0 is down"), "{stderr}");
        assert!(!String::from_utf8_lossy(&refused.stdout).contains("ready"));

        // Missing, then there but down, then up: suspd waits, says so once, then runs.
        ip(&["link", "del", "vcan0"]);
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
        let config = dir.join("wait-for-bus.toml");
        std::fs::write(&config, "[daemon]\nwait_for_bus = true\n").unwrap();
        let log = dir.join("wait-for-bus-suspd.log");
        let mut daemon = Reaped::new(
            std::process::Command::new(&suspd)
                .args(["--bus", "vcan0", "--measurements", "state", "--config"])
                .arg(&config)
                .stdout(Stdio::piped())
                .stderr(std::fs::File::create(&log).unwrap())
                .spawn()
                .unwrap(),
        );
        let stdout = daemon.stdout.take().unwrap();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut line = String::new();
            let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut line);
            let _ = ready_tx.send(line);
        });
        let not_yet = Duration::from_millis(700);
        assert!(
            ready_rx.recv_timeout(not_yet).is_err(),
            "ready without vcan0"
        );
        ip(&["link", "add", "dev", "vcan0", "type", "vcan"]);
        // As the harness makes it: CAN FD frames too.
        ip(&["link", "set", "vcan0", "mtu", "72"]);
        assert!(
            ready_rx.recv_timeout(not_yet).is_err(),
            "ready on a down vcan0"
        );
        assert!(
            daemon.try_wait().unwrap().is_none(),
            "suspd gave up waiting"
        );
        set_vcan0(true);
        let ready = ready_rx.recv_timeout(Duration::from_secs(10)).unwrap();
        assert_eq!(ready.trim(), "ready");
        // It runs on the new interface: its heartbeat is on the bus.
        let mut chassis = SocketCanTransport::open("vcan0").unwrap();
        let mut heard = sensor_faults::Heard::default();
        heard.listen(&mut chassis, Duration::from_millis(500));
        assert!(
            !heard.states.is_empty(),
            "no heartbeat on the recreated vcan0"
        );
        kill_term(&daemon);
        assert!(daemon.wait().unwrap().success());
        let text = std::fs::read_to_string(&log).unwrap();
        let waits = text
            .lines()
            .filter(|l| l.contains("waiting for the bus"))
            .count();
        assert_eq!(waits, 1, "{text}");
    });
    restore_vcan0();
    result.unwrap();
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn sensor_faults_injected_with_cansend_are_counted_by_kind() {
    with_suspd_on_vcan0(|chassis| {
        sensor_faults::rejected_frames_are_counted_by_kind(chassis, &mut |_, id, data| {
            let hex: String = data.iter().map(|b| format!("{b:02X}")).collect();
            let frame = format!("{id:03X}#{hex}");
            let status = std::process::Command::new("cansend")
                .args(["vcan0", &frame])
                .status()
                .expect("cansend (can-utils)");
            assert!(status.success(), "cansend vcan0 {frame}");
        })
    });
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn no_valid_sensor_set_on_vcan0_for_three_cycles_means_failsafe() {
    with_suspd_on_vcan0(|chassis| sensor_faults::silence_means_failsafe(chassis));
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn failsafe_on_vcan0_returns_to_active_only_after_a_run_of_good_cycles() {
    with_suspd_on_vcan0(|chassis| {
        sensor_faults::active_again_only_after_a_run_of_good_cycles(chassis)
    });
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn aliased_29_bit_and_remote_frames_on_vcan0_are_unknown_and_never_make_suspd_active() {
    with_suspd_on_vcan0(|chassis| {
        foreign_frames::aliases_alone_are_unknown_and_never_make_suspd_active(chassis)
    });
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn aliased_frames_on_vcan0_never_displace_genuine_ones() {
    with_law_on_vcan0("lqr", |chassis| {
        foreign_frames::aliases_never_displace_genuine_frames(chassis)
    });
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn error_frames_written_on_vcan0_are_counted_by_class_and_bus_off_means_failsafe() {
    // The chassis socket writes CAN_ERR_FLAG frames, as a controller driver reports faults.
    // Lockstep pacing: a cycle per set and 1 s of silence before failsafe, so a VM starved by
    // its host (sets late by several periods) cannot hold suspd in failsafe past the test's
    // window; the timer-paced recovery is the UDP variant's and the failsafe tests'.
    let lockstep = ["--lockstep".to_string()];
    let daemon = sensor_faults::start_suspd_with("vcan0", "anfsmc", &lockstep, Stdio::null());
    with_daemon_on_vcan0(daemon, |chassis| {
        foreign_frames::error_frames_are_counted_by_class_and_bus_off_means_failsafe(chassis)
    });
}

/// A child process that ends itself, within 60 s.
fn finish(mut child: Reaped, name: &str) {
    let status = wait_with_limit(&mut child, std::time::Duration::from_secs(60)).unwrap();
    assert!(status.success(), "{name} ended with {status}");
}

/// A child process stopped with SIGINT, as a user would with Ctrl-C.
fn interrupt(mut child: Reaped, name: &str) {
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let status = child.wait().unwrap();
    assert!(
        status.success() || status.code().is_none(),
        "{name} ended with {status}"
    );
}

fn can_utils(program: &str, args: &[&str], out: &Path) -> Reaped {
    Reaped::new(
        std::process::Command::new(program)
            .args(args)
            .stdout(std::fs::File::create(out).unwrap())
            .spawn()
            .unwrap_or_else(|e| panic!("{program} (can-utils): {e}")),
    )
}

/// The cantools environment `cargo test -p suspension-dbc --test cantools` installs (the VM
/// has no network, so tests/run-all runs that test first).
fn cantools_python() -> PathBuf {
    let python = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cantools-45.1.0-venv/bin/python");
    assert!(
        python.exists(),
        "{} is missing: run `cargo test -p suspension-dbc --test cantools` first",
        python.display()
    );
    python
}

/// One line of `canbusload` (worst-case bit stuffing): frames and bits in one second.
fn canbusload_seconds(output: &str, iface: &str) -> Vec<(u64, u64)> {
    output
        .lines()
        .filter_map(|line| {
            let mut fields = line.split_whitespace();
            (fields.next()? == iface).then_some(())?;
            let frames = fields.next()?.parse().ok()?;
            let bits = fields.next()?.parse().ok()?;
            Some((frames, bits))
        })
        .collect()
}

/// candump (`-L` into `capture`) and canbusload at 1 Mbit/s (into `load`) on vcan0, both
/// listening when it returns. A 32 MiB socket buffer (candump forces it as root), room for a
/// whole run: in a slow VM candump, writing its log over 9p, stalls for seconds (4 MiB once
/// dropped 7.5 % of a run). `-d` has it print the kernel's exact count of frames dropped all
/// the same (DROPCOUNT lines). It ends itself after 15 silent seconds, having read everything
/// queued: stopped by a signal, it would leave a backlog unread. The bus is silent while both
/// processes start, which took 6 s in the VM.
fn capture_vcan0(capture: &Path, load: &Path) -> (Reaped, Reaped) {
    let listening = can_receivers::receivers("vcan0");
    let candump = can_utils(
        "candump",
        &["-L", "-d", "-r", "33554432", "-T", "15000", "vcan0"],
        capture,
    );
    let canbusload = can_utils("canbusload", &["vcan0@1000000"], load);
    can_receivers::wait_for_receivers("vcan0", listening + 2);
    (candump, canbusload)
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn can_utils_capture_a_run_both_decoders_read_it_and_canbusload_agrees_with_the_dbc() {
    // Lockstep: what is checked here is the capture, the decoders and the bits per frame,
    // none of which depends on pace. In real time, three readers more on the bus left the
    // emulated VM overrunning most cycles (a send took 0.3 ms there), and some runs never
    // got the controller into control; real time on vcan0 is measured on its own below.
    let run_spec = spec("vcan-can-utils", true, 6.0);
    std::fs::create_dir_all(&run_spec.out).unwrap();
    let (capture, load) = (
        run_spec.out.join("candump.log"),
        run_spec.out.join("canbusload.txt"),
    );
    let (candump, canbusload) = capture_vcan0(&capture, &load);
    let report =
        serde_json::to_value(run(&run_spec, choose_bus(Some("vcan0")).unwrap(), |_| {}).unwrap())
            .unwrap();
    finish(candump, "candump");
    interrupt(canbusload, "canbusload");
    eprintln!(
        "overruns {}, failsafe entries {}",
        report["faults"]["overruns"], report["faults"]["failsafe_entries"]
    );

    // Every captured frame decodes with the project's decoder...
    let text = std::fs::read_to_string(&capture).unwrap();
    let mut per_id = std::collections::BTreeMap::<u32, u64>::new();
    let (drop_lines, frame_lines): (Vec<&str>, Vec<&str>) =
        text.lines().partition(|l| l.starts_with("DROPCOUNT"));
    // "DROPCOUNT: dropped N CAN frame(s) on 'vcan0' socket (total drops M)": the last total.
    let dropped: u64 = drop_lines
        .last()
        .and_then(|l| l.rsplit("total drops ").next())
        .and_then(|t| t.trim_end_matches(')').parse().ok())
        .unwrap_or(0);
    for line in frame_lines {
        let logged = canbus::candump::parse_line(line).unwrap();
        let f = logged.frame;
        assert_eq!(logged.iface, "vcan0");
        if let Err(e) = suspension_dbc::Message::from_frame(&f) {
            panic!("{line}: {e}");
        }
        *per_id.entry(f.id().raw()).or_default() += 1;
    }
    let captured: u64 = per_id.values().sum();
    let seconds = canbusload_seconds(&std::fs::read_to_string(&load).unwrap(), "vcan0@1000000");
    let on_the_bus: u64 = seconds.iter().map(|(frames, _)| frames).sum();
    eprintln!(
        "candump captured {captured} frames and reported {dropped} dropped, canbusload counted {on_the_bus}: {per_id:x?}"
    );
    // Every frame canbusload saw was captured or counted as dropped by the kernel; drops
    // (the VM's slow CPUs) are bounded at 1 %. canbusload has no drop count of its own and a
    // default socket buffer: in clean VM runs here it saw 0.3-0.4 % fewer frames than
    // candump's kernel-checked count (up to 7 % with other load on the host), so its
    // shortfall is bounded at 5 %, not held at zero.
    assert!(
        on_the_bus <= captured + dropped,
        "canbusload saw {on_the_bus} frames, candump {captured} and {dropped} dropped"
    );
    assert!(
        (captured + dropped - on_the_bus) * 20 <= captured + dropped,
        "canbusload missed {} of {} frames",
        captured + dropped - on_the_bus,
        captured + dropped
    );
    assert!(
        dropped * 100 <= on_the_bus,
        "{dropped} of {on_the_bus} frames dropped by candump's socket"
    );
    assert!(captured > 6 * 3000 / 2, "{captured} frames in a 6 s run");
    assert_eq!(
        per_id.len(),
        10,
        "every message of the session: {per_id:x?}"
    );

    // ...and with cantools.
    let dbc = Path::new(env!("CARGO_MANIFEST_DIR")).join("../dbc/suspension.dbc");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../dbc/tests/cantools_check.py");
    let out = std::process::Command::new(cantools_python())
        .args(["-W", "error"])
        .arg(&script)
        .arg(&dbc)
        .arg("candump")
        .arg(&capture)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "cantools: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let decoded: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("cantools: {decoded}");
    assert_eq!(decoded["frames"].as_u64(), Some(captured));

    // canbusload against the DBC: every frame of the session is an 8-byte classic frame
    // with an 11-bit id, so the run's bits are its frames times the DBC's worst-case frame
    // length (135 bits), exactly, whatever the VM's pace. Each second's are within one
    // frame of that: canbusload reads its frame and bit counters apart, and one frame's bits
    // were seen in the next second's figure (4,094 frames and 4,093 frames' bits, then
    // 4,252 and 4,253).
    eprintln!("canbusload (frames, bits) per second: {seconds:?}");
    let frame_bits = u64::from(suspension_dbc::bus_load::worst_case_frame_bits(8));
    let (frames, bits) = seconds
        .iter()
        .fold((0, 0), |(f, b), (frames, bits)| (f + frames, b + bits));
    assert_eq!(
        bits,
        frames * frame_bits,
        "canbusload over the run: {seconds:?}"
    );
    for (frames, bits) in &seconds {
        assert!(
            bits.abs_diff(frames * frame_bits) <= frame_bits,
            "canbusload second of {frames} frames: {bits} bits"
        );
    }
    // The load against the DBC's cycle times, exactly: in lockstep each simulated second
    // carries what one second of the car does, so every message of the session appears its
    // rate times the run's length, to one frame (the closing zero-force command, a status
    // frame at either end). The load per wall second is the VM's pace and is not held.
    let rate = suspension_dbc::bus_load::default_control_rate_hz();
    let duration = run_spec.duration.unwrap();
    let mut bits = 0.0;
    let session = suspension_dbc::bus_load::MeasurementGroup::State;
    for m in suspension_dbc::MESSAGES
        .iter()
        .filter(|m| session.includes(m.group))
    {
        let expected = suspension_dbc::bus_load::frame_rate_hz(m, rate) * duration;
        let seen = per_id.get(&u32::from(m.id)).copied().unwrap_or(0);
        assert!(
            (seen as f64 - expected).abs() <= 1.0,
            "{}: {seen} frames in {duration} s, the DBC says {expected}",
            m.name
        );
        bits += (seen * frame_bits) as f64;
    }
    let computed = suspension_dbc::bus_load::bits_per_second(session, rate);
    eprintln!(
        "captured {:.0} bit per simulated second, DBC {computed} bit/s at {rate} Hz: {:+.3} %",
        bits / duration,
        100.0 * (bits / duration / computed - 1.0)
    );
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn hil_latency_on_vcan0_writes_every_figure_of_every_stage() {
    // At 100 Hz, as the fault tests: in the emulated VM a 500 Hz suspd overran so often
    // that a CI run never armed the emulator (no 5 ACTIVE heartbeats in 30 s). The figures'
    // completeness does not depend on the rate; at 500 Hz it runs over UDP in `processes`.
    let json = latency_json::run_short_form(
        "vcan0",
        VM_REAL_TIME_RATE_HZ,
        Path::new(env!("CARGO_TARGET_TMPDIR")).join("vcan-latency"),
    );
    assert_eq!(json["bus"], "SocketCAN vcan0");
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn as_nobody_with_the_units_capabilities_suspd_runs_at_sched_fifo_on_vcan0_and_without_cap_sys_nice_warns(
) {
    // The STATE path: the sensor path's observer design takes long in the emulated VM, and
    // privileges do not depend on it.
    let rate = VM_REAL_TIME_RATE_HZ.to_string();
    unprivileged::with_the_units_capabilities_fifo_and_without_sys_nice_a_warning(
        "vcan0",
        &["--measurements", "state", "--rate", &rate],
    );
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn secoc_on_vcan0_in_can_fd_refuses_every_attack_by_kind_and_stays_byte_identical() {
    use canbus::Transport;
    use hil::attack::{Attack, Attacker};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    // A node on the bus: it overhears suspd's commands and answers, and after each command
    // sends every copy attack (it cannot hold a frame back on a broadcast bus), until the
    // emulator's status reports the step before the last 50.
    let duration = 6.0;
    let mut run_spec = spec("vcan-secoc", true, duration);
    run_spec.secoc = true;
    let key_file = run_spec.out.join("secoc.key");
    let stop = Arc::new(AtomicBool::new(false));
    let stop_attack = Arc::clone(&stop);
    let last_step = duration * 500.0 - 50.0;
    let attacker = std::thread::spawn(move || {
        let mut bus = SocketCanTransport::open("vcan0").unwrap();
        let mut attacker: Option<Attacker> = None;
        let mut finished = false;
        while !stop_attack.load(Ordering::Relaxed) {
            let Some(r) = bus.recv_timeout(Duration::from_millis(20)).unwrap() else {
                continue;
            };
            let Some(frame) = r.frame() else { continue };
            if let Ok(status) = suspension_dbc::EmuStatus::from_frame(frame) {
                let running =
                    status.emu_run_state_value() == Some(suspension_dbc::EmuRunState::Running);
                finished |= running && status.sim_step() >= last_step;
            }
            if finished || !frame.is_fd() {
                continue;
            }
            let a = attacker.get_or_insert_with(|| {
                let key: [u8; 16] = std::fs::read(&key_file).unwrap().try_into().unwrap();
                Attacker::new(key, 3)
                    .all_at_once()
                    .without_reordering()
                    .recording()
            });
            // The first frame is the one overheard: already on the bus.
            for forged in a.relay(frame).iter().skip(1) {
                bus.send(forged).unwrap();
            }
        }
        attacker
    });
    let report = run(&run_spec, choose_bus(Some("vcan0")).unwrap(), |_| {});
    stop.store(true, Ordering::Relaxed);
    let attacker = attacker
        .join()
        .unwrap()
        .expect("the attacker overheard commands");
    let report = report.unwrap();
    assert_eq!(
        serde_json::to_string(&serde_json::to_value(report.metrics).unwrap()).unwrap(),
        serde_json::to_string(&in_process(duration, 500.0, Measurements::State)).unwrap()
    );
    let got = report.faults.secoc.clone().unwrap();
    // What the emulator read: the attacker's last frames may come after the emulator's
    // last read when the attacker lags behind the lockstep run in the VM.
    let log = std::fs::read_to_string(run_spec.out.join("can.log")).unwrap();
    let read: Vec<canbus::CanFrame> = log
        .lines()
        .map(|l| canbus::candump::parse_line(l).unwrap().frame)
        .collect();
    let back = attacker.read_back(read);
    eprintln!(
        "vcan0 SecOC verdicts {got:?}; attack frames {:?}, authentic {}, sync responses {}; read {:?}, {} sent after the emulator's last read",
        attacker.sent, attacker.authentic, attacker.responses, back.refusals, back.unread
    );
    let sent: u64 = attacker.sent.iter().sum();
    let first_unread = back.first_unread.map(|f| {
        let line = canbus::candump::format_line(Duration::ZERO, "vcan0", &f);
        let frame = line
            .split_whitespace()
            .nth(2)
            .unwrap_or_default()
            .to_string();
        let at: Vec<usize> = log
            .lines()
            .enumerate()
            .filter(|(_, l)| l.ends_with(&frame))
            .map(|(i, _)| i)
            .collect();
        format!("{frame} at log lines {at:?} of {}", log.lines().count())
    });
    assert!(
        back.unread * 20 <= sent,
        "{} of {sent} attack frames never read: more than 5 %; the first {first_unread:?}",
        back.unread
    );
    for (kind, read) in &back.refusals {
        if kind == "replay" {
            // A sync response that answers a request the emulator has replaced (it asks
            // again every SYNC_REQUEST_PERIOD_S until answered) is refused as a replay.
            let late = got[kind].saturating_sub(*read);
            assert!(
                got[kind] >= *read && late <= attacker.responses,
                "replay: {got:?}, {read} read, {} responses",
                attacker.responses
            );
        } else {
            assert_eq!(got[kind], *read, "{kind}: {got:?}");
        }
    }
    assert_eq!(got["stale_freshness"], 0);
    assert_eq!(got["unsynchronised"], 0);
    // Every authentic command the attacker overheard, and the last 50 it let be, accepted.
    assert!(got["accepted"] >= attacker.authentic, "{got:?}");
    assert_eq!(got["accepted"], 3000, "{got:?}");
    assert!(attacker.sent_of(Attack::Replay) >= 2900);
    // CAN FD on the wire: the authenticated frame; the only plain commands, the attacker's.
    assert!(log.contains(" vcan0 102##"));
    let plain = log
        .lines()
        .filter(|l| l.contains(" vcan0 100#") || l.contains(" vcan0 101#"))
        .count() as u64;
    assert_eq!(plain, back.refusals["unauthenticated"]);
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn with_secoc_on_vcan0_the_capture_matches_the_dbc_and_canbusload_the_classic_frames() {
    use suspension_dbc::bus_load::{frame_rate_hz, frame_time_s, worst_case_frame_bits};
    // Lockstep, as the capture test above: counts per simulated second, whatever the VM's
    // pace. canbusload (can-utils 2020.11) reads classic frames only; the CAN FD ones are
    // counted from candump's capture.
    let mut run_spec = spec("vcan-secoc-load", true, 6.0);
    run_spec.secoc = true;
    std::fs::create_dir_all(&run_spec.out).unwrap();
    let (capture, load) = (
        run_spec.out.join("candump.log"),
        run_spec.out.join("canbusload.txt"),
    );
    let (candump, canbusload) = capture_vcan0(&capture, &load);
    let report = run(&run_spec, choose_bus(Some("vcan0")).unwrap(), |_| {}).unwrap();
    finish(candump, "candump");
    interrupt(canbusload, "canbusload");
    let text = std::fs::read_to_string(&capture).unwrap();
    let mut per_id = std::collections::BTreeMap::<u16, u64>::new();
    for line in text.lines().filter(|l| !l.starts_with("DROPCOUNT")) {
        let frame = canbus::candump::parse_line(line).unwrap().frame;
        let message =
            suspension_dbc::Message::from_frame(&frame).unwrap_or_else(|e| panic!("{line}: {e}"));
        *per_id.entry(message.spec().id).or_default() += 1;
    }
    eprintln!(
        "captured per id: {per_id:x?}; verdicts {:?}",
        report.faults.secoc
    );
    let rate = suspension_dbc::bus_load::default_control_rate_hz();
    let duration = run_spec.duration.unwrap();
    let session = suspension_dbc::bus_load::MeasurementGroup::State;
    let (mut classic_bits, mut busy_s) = (0u64, 0.0);
    for m in suspension_dbc::MESSAGES.iter() {
        let seen = per_id.get(&m.id).copied().unwrap_or(0);
        let on_demand = m.group == suspension_dbc::FrameGroup::Secoc
            && m.secured.is_some_and(|s| s.freshness.is_none());
        let present = match m.group {
            suspension_dbc::FrameGroup::Command => false,
            suspension_dbc::FrameGroup::Secoc => true,
            g => session.includes(g),
        };
        if !present {
            assert_eq!(seen, 0, "{} on the bus with SecOC on", m.name);
        } else if on_demand {
            // One request and its answer before the road; at most its worst-case rate.
            assert!(seen >= 1, "{}: {seen}", m.name);
            assert!(
                seen as f64 <= frame_rate_hz(m, rate) * duration + 1.0,
                "{}",
                m.name
            );
        } else {
            let expected = frame_rate_hz(m, rate) * duration;
            assert!(
                (seen as f64 - expected).abs() <= 1.0,
                "{}: {seen} frames in {duration} s, the DBC says {expected}",
                m.name
            );
        }
        if !m.fd {
            classic_bits += seen * u64::from(worst_case_frame_bits(8));
        }
        busy_s += seen as f64 * frame_time_s(m, 1e6, 2e6);
    }
    // The load the capture carries per simulated second is within the table's worst case.
    let table = suspension_dbc::bus_load::worst_case_load_with(true, rate, 1e6, 2e6);
    eprintln!(
        "SecOC session: {:.1} % of 1 Mbit/s + 2 Mbit/s per simulated second (table {:.1} %)",
        100.0 * busy_s / duration,
        100.0 * table
    );
    assert!(busy_s / duration <= table);
    // canbusload on the classic frames: its bits against the capture's, within 10 %.
    let seconds = canbusload_seconds(&std::fs::read_to_string(&load).unwrap(), "vcan0@1000000");
    let counted: u64 = seconds.iter().map(|(_, bits)| bits).sum();
    eprintln!("canbusload counted {counted} bits of classic frames, the capture {classic_bits}");
    assert!(
        counted as f64 >= 0.9 * classic_bits as f64 && counted as f64 <= 1.1 * classic_bits as f64,
        "canbusload {counted} bits, capture {classic_bits}"
    );
}

/// vcan1, a second CAN FD segment, made for one test and deleted after it.
struct SecondSegment;

impl SecondSegment {
    fn make() -> Self {
        if Path::new("/sys/class/net/vcan1").exists() {
            ip(&["link", "delete", "vcan1"]);
        }
        ip(&["link", "add", "dev", "vcan1", "type", "vcan"]);
        ip(&["link", "set", "vcan1", "mtu", "72"]);
        ip(&["link", "set", "up", "vcan1"]);
        Self
    }
}

impl Drop for SecondSegment {
    fn drop(&mut self) {
        let _ = std::process::Command::new("ip")
            .args(["link", "delete", "vcan1"])
            .status();
    }
}

#[test]
#[ignore = "needs a real vcan0: run through tests/vcan-harness (tests/run-all does)"]
fn secoc_through_a_gateway_on_can_fd_refuses_10000_of_every_attack_by_kind() {
    // suspd on vcan0, the actuators on vcan1, and between them a gateway that attacks: every
    // other command held back until after the next, each copy attack after the others.
    // Real time (a held command would stall lockstep), at the VM's rate: 10,000 reordered
    // commands need 20,000 commands.
    let _vcan1 = SecondSegment::make();
    let duration = SECOC_GATEWAY_SECONDS;
    let spec = HilRun {
        rate_hz: Some(SECOC_GATEWAY_RATE_HZ),
        secoc: true,
        ..spec("vcan-secoc-gateway", false, duration)
    };
    let open = |iface| -> Box<dyn canbus::Transport> {
        Box::new(SocketCanTransport::open(iface).unwrap())
    };
    let gateway = relay::Relay::start(
        relay::Attacking::new(spec.out.join("secoc.key")),
        open("vcan0"),
        open("vcan1"),
        duration * SECOC_GATEWAY_RATE_HZ - 50.0,
    );
    let bus = (
        "vcan0".to_string(),
        "vcan1".to_string(),
        "CAN FD: vcan0 and vcan1 through a gateway".to_string(),
    );
    let report = run(&spec, bus, |_| {});
    let attacker = gateway
        .stop()
        .attacker
        .expect("the gateway saw authenticated commands");
    let report = report.unwrap();
    let got = report.faults.secoc.clone().unwrap();
    eprintln!(
        "gateway vcan0 -> vcan1: verdicts {got:?}; attack frames {:?}, authentic {}; \
         suspd overruns {}, failsafe entries {}",
        attacker.sent, attacker.authentic, report.faults.overruns, report.faults.failsafe_entries
    );
    // Everything the attacker sent, the emulator read: each frame has its verdict.
    relay::assert_every_attack_refused_by_kind(&got, &attacker);
    // CAN FD on both segments: the actuators read the authenticated frame on vcan1.
    let log = std::fs::read_to_string(spec.out.join("can.log")).unwrap();
    assert!(log.contains(" vcan1 102##"));
}
