//! Authenticated commands in the closed loop over the in-process bus.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use hil::lockstep::{run, Bench};
use plant_emulator::road::RoadSpec;
use suspd::config::Measurements;
use suspd::laws::LawName;
use suspension_dbc::AuthVerdict;

#[path = "util/relay.rs"]
mod relay;
use relay::{Attacking, Down, Relay};
#[path = "util/secoc_real_time.rs"]
mod secoc_real_time;
use secoc_real_time::{secoc_within_1_percent_of_plain, Scale};

fn bench(secoc: bool) -> Bench {
    let mut bench = Bench::new(RoadSpec::PaperBumps, 20.0, 1, Some(6.0)).unwrap();
    bench.measurements = Measurements::Sensor;
    bench.secoc_key = secoc.then_some(*b"0123456789abcdef");
    bench
}

#[test]
fn secoc_leaves_the_closed_loop_byte_identical_and_accepts_every_command() {
    let plain = run(&bench(false).spec(LawName::Lqr), |_| {}).unwrap();
    let secured = run(&bench(true).spec(LawName::Lqr), |_| {}).unwrap();
    assert_eq!(
        serde_json::to_string(&plain.metrics).unwrap(),
        serde_json::to_string(&secured.metrics).unwrap()
    );
    assert_eq!(plain.trace, secured.trace);
    assert!(plain.secoc_counts.is_none());
    let counts = secured.secoc_counts.unwrap();
    assert_eq!(counts[AuthVerdict::Accepted.index()], secured.cycles);
    assert_eq!(counts.iter().sum::<u64>(), secured.cycles, "{counts:?}");
    assert_eq!(secured.controller.secoc_trip(), Some(1));
}

/// Every frame a port holds now (the in-process bus delivers at once).
fn drain(port: &mut canbus::InProcessPort) -> Vec<canbus::CanFrame> {
    use canbus::Transport;
    let mut frames = Vec::new();
    while let Some(r) = port.recv_timeout(std::time::Duration::ZERO).unwrap() {
        if let Some(f) = r.frame() {
            frames.push(*f);
        }
    }
    frames
}

#[test]
fn over_the_in_process_bus_every_attack_is_refused_by_kind_and_every_authentic_command_taken() {
    use canbus::{InProcessBus, Transport};
    use hil::attack::{Attack, Attacker};
    use plant_emulator::frames::CommandVerdict;
    use suspension_dbc::secoc::{CommandKey, CommandSigner, CommandVerifier};

    const KEY: [u8; 16] = *b"in-process-key!!";
    let per_kind = 10_000u64;
    let cycles = per_kind * Attack::ALL.len() as u64 + 1;
    let bench = Bench::new(
        "iso8608:C".parse().unwrap(),
        20.0,
        1,
        Some(cycles as f64 / 500.0 + 0.1),
    )
    .unwrap();
    let car = plant_emulator::Car::new(bench.car.clone());
    let g = &bench.car.geometry;
    let road = bench
        .road
        .build(bench.drive, g.cg_to_front_axle + g.cg_to_rear_axle)
        .unwrap();
    let sim = plant_emulator::sim::Simulation::new(car, road);
    let dt = 1.0 / 500.0;
    let steps = (dt / sim.dt()).round() as u64;
    let mut plant = plant_emulator::node::PlantNode::new(sim, steps, false, Default::default())
        .with_secoc(
            plant_emulator::secured_commands::AuthenticatedCommands::new(
                CommandVerifier::new(CommandKey::new(KEY), 0),
                Default::default(),
            ),
        );
    let law = suspd::laws::build(LawName::Skyhook, &bench.laws, &bench.vehicle, dt).unwrap();
    let mut controller = suspd::controller::ControllerCore::new(law, Default::default())
        .with_secoc(suspd::secured_commands::SecuredCommandEncoder::new(
            CommandSigner::new(CommandKey::new(KEY), 1),
        ));
    // suspd's bus and the actuators' bus, the attacker in between.
    let (suspd_bus, actuator_bus) = (InProcessBus::new(), InProcessBus::new());
    let (mut suspd_port, mut attacker_up) = (suspd_bus.port(), suspd_bus.port());
    let (mut attacker_down, mut plant_port) = (actuator_bus.port(), actuator_bus.port());
    let mut attacker = Attacker::new(KEY, 42);
    let mut applied = 0u64;
    for cycle in 0..cycles {
        let nonce = || suspension_dbc::secoc::fresh_nonce().ok();
        let status_cycle = plant.is_status_cycle(cycle);
        for f in plant.secoc_frames(status_cycle, nonce) {
            plant_port.send(&f).unwrap();
        }
        for f in plant.measurement_frames() {
            plant_port.send(&f).unwrap();
        }
        for f in drain(&mut attacker_down) {
            attacker_up.send(&f).unwrap();
        }
        for f in drain(&mut suspd_port) {
            controller.on_frame(&f);
        }
        let out = controller.cycle(dt);
        for f in out.sync_response.iter().chain(out.command_frames.iter()) {
            suspd_port.send(f).unwrap();
        }
        for f in drain(&mut attacker_up) {
            for g in attacker.relay(&f) {
                attacker_down.send(&g).unwrap();
            }
        }
        for f in drain(&mut plant_port) {
            if let CommandVerdict::Command(_) = plant.on_frame(&f) {
                applied += 1;
            }
        }
        plant.advance();
    }
    // The command still held back comes last, and is stale.
    let held = attacker.release();
    if let Some(held) = &held {
        plant.on_frame(held);
    }
    let counts = plant.secoc_counts().unwrap();
    let got = |v: AuthVerdict| counts[v.index()];
    for attack in Attack::ALL {
        assert!(
            attacker.sent_of(attack) >= per_kind,
            "{attack:?}: {}",
            attacker.sent_of(attack)
        );
    }
    for (kind, sent) in attacker.expected_refusals() {
        let verdict = AuthVerdict::ALL
            .into_iter()
            .find(|v| v.as_str().replace('-', "_") == kind)
            .unwrap();
        assert_eq!(got(verdict), sent, "{kind}");
    }
    assert_eq!(got(AuthVerdict::Accepted), attacker.delivered_in_order());
    assert_eq!(applied, attacker.delivered_in_order());
    assert_eq!(got(AuthVerdict::Unsynchronised), 0);
    eprintln!(
        "verdicts {counts:?}, attack frames {:?}, authentic {}",
        attacker.sent, attacker.authentic
    );
}

fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|p| p.into_inner())
}

fn out_dir(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn udp_run(name: &str, lockstep: bool, duration: f64) -> hil::hil_run::HilRun {
    hil::hil_run::HilRun {
        measurements: "sensor".into(),
        controller: "anfsmc-eq".into(),
        road: "paper-bumps".into(),
        speed: 20.0,
        seed: 1,
        duration: Some(duration),
        lockstep,
        frame_triggered: false,
        rate_hz: None,
        bus: Some("udp".into()),
        out: out_dir(name),
        bin_dir: hil::hil_run::sibling_binaries().unwrap(),
        realtime: hil::realtime::RealtimePlan::where_permitted(),
        sensor_faults: Vec::new(),
        inject: Vec::new(),
        suspd_config: None,
        secoc: true,
    }
}

#[test]
fn hil_run_secoc_lockstep_over_udp_is_byte_identical_to_the_in_process_loop() {
    let _serial = serial();
    let spec = udp_run("secoc-lockstep", true, 6.0);
    let bus = hil::hil_run::choose_bus(Some("udp")).unwrap();
    let report = hil::hil_run::run(&spec, bus, |_| {}).unwrap();
    let mut bench = Bench::new(RoadSpec::PaperBumps, 20.0, 1, Some(6.0)).unwrap();
    bench.measurements = Measurements::Sensor;
    bench.secoc_key = Some(*b"any key will do!");
    let reference = run(&bench.spec(LawName::AnfsmcEq), |_| {}).unwrap();
    assert_eq!(
        serde_json::to_string(&report.metrics).unwrap(),
        serde_json::to_string(&reference.metrics).unwrap()
    );
    let verdicts = report.faults.secoc.unwrap();
    assert_eq!(verdicts["accepted"], reference.cycles, "{verdicts:?}");
    assert_eq!(
        verdicts.values().sum::<u64>(),
        reference.cycles,
        "{verdicts:?}"
    );
    // The key was made for the run, readable by its owner only.
    use std::os::unix::fs::PermissionsExt;
    let key = std::fs::metadata(spec.out.join("secoc.key")).unwrap();
    assert_eq!(key.permissions().mode() & 0o777, 0o600);
    assert_eq!(key.len(), 16);
    // The authenticated frame was on the wire, CAN FD, and no plain command.
    let log = std::fs::read_to_string(spec.out.join("can.log")).unwrap();
    assert!(log.contains(" udp0 102##") && !log.contains(" udp0 100#"));
}

/// A free UDP port on loopback.
fn free_port() -> u16 {
    hil::ports::loopback_udp_pair().unwrap().0.port()
}

/// Records suspd's authenticated commands, and puts one recorded earlier before each
/// command it passes on.
#[derive(Default)]
struct Replaying {
    recorded: Vec<canbus::CanFrame>,
    replay: std::collections::VecDeque<canbus::CanFrame>,
    replayed: u64,
}

impl Down for Replaying {
    fn relay(&mut self, frame: &canbus::CanFrame, _on_the_road: bool) -> Vec<canbus::CanFrame> {
        if suspension_dbc::SuspCmdAuth::from_frame(frame).is_err() {
            return vec![*frame];
        }
        self.recorded.push(*frame);
        match self.replay.pop_front() {
            Some(old) => {
                self.replayed += 1;
                vec![old, *frame]
            }
            None => vec![*frame],
        }
    }
}

/// A relay on four free loopback ports (suspd, the relay's two ends, the emulator), and the
/// bus specifications (suspd's, the emulator's, described) that put the processes on it.
fn through_a_relay<D: Down>(down: D, last_step: f64) -> (Relay<D>, (String, String, String)) {
    let addr = |p: u16| std::net::SocketAddr::from(([127, 0, 0, 1], p));
    let [suspd, relay_up, relay_down, emulator] =
        [free_port(), free_port(), free_port(), free_port()].map(addr);
    let udp = |config| -> Box<dyn canbus::Transport> {
        Box::new(canbus::UdpTransport::open(config).unwrap())
    };
    let relay = Relay::start(
        down,
        udp(canbus::UdpConfig::new(relay_up, suspd)),
        udp(canbus::UdpConfig::new(relay_down, emulator)),
        last_step,
    );
    let bus = (
        format!("udp:{suspd},{relay_up}"),
        format!("udp:{emulator},{relay_down}"),
        "CAN over UDP through a relay".to_string(),
    );
    (relay, bus)
}

#[test]
fn over_udp_in_real_time_every_attack_is_refused_by_kind_and_authentic_commands_taken() {
    let _serial = serial();
    // 21,500 cycles: every other command held back, each of the others attacked six ways
    // (suspd may skip a few per cent of its cycles on a loaded machine; 20,000 commands are
    // needed).
    // 10,000 of each attack need suspd to send nearly every cycle's command: a host
    // stalled past its limit (in CI, 18 % of a run: suspd sent 17,116 in 21,500 cycles)
    // says nothing of SecOC, and the run goes again.
    let mut attempt = 0;
    let (report, attacker) = hil::quiet_host::on_a_quiet_host(
        "a real-time run through an attacking relay",
        &hil::realtime::RealtimePlan::where_permitted(),
        || {
            attempt += 1;
            let spec = udp_run(&format!("secoc-attacked-{attempt}"), false, 43.0);
            let (relay, bus) = through_a_relay(
                Attacking::new(spec.out.join("secoc.key")),
                43.0 * 500.0 - 50.0,
            );
            let report = hil::hil_run::run(&spec, bus, |_| {});
            let attacker = relay
                .stop()
                .attacker
                .expect("the relay saw authenticated commands");
            (report.unwrap(), attacker)
        },
    );
    let got = report.faults.secoc.clone().unwrap();
    eprintln!(
        "actuators' verdicts {got:?}; attack frames {:?}, authentic {}",
        attacker.sent, attacker.authentic
    );
    // Everything the attacker sent, the emulator read: each frame has its verdict.
    relay::assert_every_attack_refused_by_kind(&got, &attacker);
    // Only the commands before the actuators had their window went unverified.
    assert!(got["unsynchronised"] <= 5, "{got:?}");
    // (suspd's failsafe entries on a loaded machine are the sensor path's matter, not this
    // test's: the actuators' verdicts do not depend on them.)
    eprintln!("suspd failsafe entries: {}", report.faults.failsafe_entries);
}

/// Runs a binary to its end; (exit code, stderr).
fn outcome(bin: &str, args: &[&str]) -> (Option<i32>, String) {
    let out = std::process::Command::new(hil::hil_run::sibling_binaries().unwrap().join(bin))
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `suspd --check` with SecOC on this key file and state file.
fn suspd_check(key: &str, state: &str) -> (Option<i32>, String) {
    outcome(
        "suspd",
        &[
            "--secoc",
            "--secoc-key",
            key,
            "--secoc-state",
            state,
            "--check",
        ],
    )
}

#[test]
fn bad_key_files_and_a_corrupt_state_file_are_one_line_and_exit_1_on_both_sides() {
    use std::os::unix::fs::PermissionsExt;
    let _serial = serial();
    let dir = out_dir("secoc-bad-files");
    std::fs::create_dir_all(&dir).unwrap();
    let key = |name: &str, bytes: &[u8], mode: u32| {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        path.to_str().unwrap().to_string()
    };
    let good = key("good.key", &[7; 16], 0o600);
    let others = key("others.key", &[7; 16], 0o644);
    let group = key("group.key", &[7; 16], 0o640);
    let short = key("short.key", &[7; 15], 0o600);
    let hex = key("hex.key", b"00112233445566778899aabbccddeeff\n", 0o600);
    let foreign = key("foreign.key", &[7; 16], 0o600);
    std::os::unix::fs::chown(&foreign, Some(65534), Some(65534)).unwrap();
    let missing = dir.join("missing.key").to_str().unwrap().to_string();
    let state = dir.join("state").to_str().unwrap().to_string();
    for (file, expected) in [
        (&others, "mode 0644 lets group or others at it"),
        (&group, "mode 0640 lets group or others at it"),
        (&short, "key file of 15 bytes"),
        (&foreign, "owned by uid 65534"),
        (&missing, "no key file"),
    ] {
        let suspd = suspd_check(file, &state);
        let emulator = outcome(
            "plant-emulator",
            &[
                "run",
                "--bus",
                "udp:127.0.0.1:0,127.0.0.1:9",
                "--secoc",
                "--secoc-key",
                file,
            ],
        );
        for (who, (code, stderr)) in [("suspd", suspd), ("plant-emulator", emulator)] {
            assert_eq!(code, Some(1), "{who} {file}: {stderr}");
            assert_eq!(stderr.trim().lines().count(), 1, "{who} {file}: {stderr}");
            assert!(
                stderr.contains(expected) && stderr.contains(file.as_str()),
                "{who}: {stderr}"
            );
            // Nothing of a key is printed.
            assert!(!stderr.contains("07070707"), "{stderr}");
        }
    }
    for file in [&good, &hex] {
        let (code, stderr) = suspd_check(file, &state);
        assert_eq!(code, Some(0), "{file}: {stderr}");
    }
    // A state file that fails its checksum is refused, and left as it was.
    let corrupt = dir.join("corrupt.fv");
    std::fs::write(&corrupt, b"SECOCFV1\0\0\0\x05\0\0\0\0\xde\xad\xbe\xef").unwrap();
    let corrupt_s = corrupt.to_str().unwrap();
    let suspd = outcome(
        "suspd",
        &[
            "--secoc",
            "--secoc-key",
            &good,
            "--secoc-state",
            corrupt_s,
            "--bus",
            "udp:127.0.0.1:0,127.0.0.1:9",
            "--no-rt",
        ],
    );
    let emulator = outcome(
        "plant-emulator",
        &[
            "run",
            "--bus",
            "udp:127.0.0.1:0,127.0.0.1:9",
            "--secoc",
            "--secoc-key",
            &good,
            "--secoc-state",
            corrupt_s,
        ],
    );
    for (who, (code, stderr)) in [("suspd", suspd), ("plant-emulator", emulator)] {
        assert_eq!(code, Some(1), "{who}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{who}: {stderr}");
        assert!(
            stderr.contains("corrupt") && stderr.contains(corrupt_s),
            "{who}: {stderr}"
        );
    }
    assert_eq!(
        std::fs::read(&corrupt).unwrap(),
        b"SECOCFV1\0\0\0\x05\0\0\0\0\xde\xad\xbe\xef"
    );
}

#[test]
fn over_udp_commands_recorded_before_both_sides_restart_are_refused_after() {
    let _serial = serial();
    // Two lockstep runs into one directory: the second goes on with the first's key and both
    // sides' state files, as a vehicle's next start does.
    let first = udp_run("secoc-restart", true, 20.2);
    let (relay, bus) = through_a_relay(Replaying::default(), f64::INFINITY);
    let report = hil::hil_run::run(&first, bus, |_| {}).unwrap();
    let recorded = relay.stop().recorded;
    assert!(recorded.len() >= 10_000, "{}", recorded.len());
    assert_eq!(report.faults.secoc.unwrap()["accepted"], 10_100);

    let mut second = first.clone();
    second.duration = Some(21.0);
    let (relay, bus) = through_a_relay(
        Replaying {
            replay: recorded.into_iter().collect(),
            ..Replaying::default()
        },
        f64::INFINITY,
    );
    let report = hil::hil_run::run(&second, bus, |_| {}).unwrap();
    let replaying = relay.stop();
    let got = report.faults.secoc.unwrap();
    eprintln!(
        "after the restart: {got:?}, {} replayed",
        replaying.replayed
    );
    assert!(replaying.replayed >= 10_000, "{}", replaying.replayed);
    // Frames of the first trip: they fail their MAC in the second trip's window and verify
    // at the freshness the first run's end rebuilds them to.
    assert_eq!(got["replay"], replaying.replayed, "{got:?}");
    assert_eq!(got["accepted"], 10_500, "{got:?}");
    assert_eq!(
        got.values().sum::<u64>(),
        10_500 + replaying.replayed,
        "{got:?}"
    );
    let trip = suspension_dbc::secoc::StateFile::new(second.out.join("suspd-secoc.fv"))
        .load()
        .unwrap()
        .unwrap()
        .trip;
    assert_eq!(trip, 2);
}

#[test]
fn hil_run_secoc_in_real_time_over_udp_is_within_1_percent_of_the_run_without_it() {
    let _serial = serial();
    // The STATE path: the sensor path's displacement estimates start the road from whatever
    // the observer and the law made of arming's cycles, which real time does not repeat
    // (two runs of it differ by 0.4-0.8 % in seat and heave displacement with or without
    // SecOC); from the full state, what is left between two runs is what SecOC changes.
    let spec = hil::hil_run::HilRun {
        measurements: "state".into(),
        ..udp_run("secoc-real-time", false, 6.0)
    };
    secoc_within_1_percent_of_plain(&spec, "udp", Scale::Figure, hil::quiet_host::ATTEMPTS);
}
