//! Arming: the road waits for a steady run of ACTIVE heartbeats with an unchanged failsafe
//! count, and gives up with a clear error when no controller takes control; meanwhile the
//! car stands, answering commands, its sensors fresh every set, and the road starts with it.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::time::{Duration, Instant};

use canbus::{CanFrame, CanId, InProcessBus, Transport};
use plant_emulator::arming::{arm, ArmError, Flat, STEADY_HEARTBEATS};
use plant_emulator::node::{Measurements, PlantNode};
use plant_emulator::sim::Simulation;
use plant_emulator::{Car, CarParams};
use suspension_dbc::e2e::{E2eConfig, E2eSender};
use suspension_dbc::{SuspCmdCorners, SuspCmdSeat, SuspdHeartbeat, SuspdState};

fn node() -> PlantNode {
    let sim = Simulation::new(Car::new(CarParams::default()), Box::new(Flat));
    PlantNode::new(sim, 2, false, E2eConfig::default())
}

/// Receives until a frame with `id` (the first of a set) arrives, or 500 ms pass.
fn wait_for(port: &mut canbus::InProcessPort, id: u32) {
    while port
        .recv_timeout(Duration::from_millis(500))
        .unwrap()
        .is_some_and(|r| r.frame().is_none_or(|f| f.id().raw() != id))
    {}
}

/// A heartbeat frame, E2E-protected by `e2e`.
fn heartbeat(e2e: &mut E2eSender, state: SuspdState, entries: f64) -> CanFrame {
    let mut hb = SuspdHeartbeat::new();
    hb.set_suspd_state_value(state);
    hb.set_failsafe_entries(entries).unwrap();
    hb.set_overruns(7.0).unwrap();
    e2e.protect(SuspdHeartbeat::SPEC, hb.bytes_mut());
    CanFrame::from_payload(CanId::Standard(SuspdHeartbeat::ID), *hb.bytes())
}

/// A controller's heartbeats: each (state, failsafe entries) sent once the emulator has
/// published a set.
fn controller(bus: InProcessBus, beats: Vec<(SuspdState, f64)>) -> std::thread::JoinHandle<()> {
    let mut port = bus.port();
    std::thread::spawn(move || {
        let mut e2e = E2eSender::new();
        for (state, entries) in beats {
            // Wait for a STATE set, then answer it with a heartbeat.
            wait_for(&mut port, 0x200);
            if port.send(&heartbeat(&mut e2e, state, entries)).is_err() {
                return;
            }
        }
    })
}

#[test]
fn the_road_waits_for_a_steady_run_of_active_heartbeats() {
    use SuspdState::{Active, Failsafe, WaitingForSensors};
    let bus = InProcessBus::new();
    let mut emulator = bus.port();
    // Waiting, two active, a failsafe (count 1), then active: the steady run starts after
    // the failsafe and arms on the last beat.
    let mut beats = vec![
        (WaitingForSensors, 0.0),
        (Active, 0.0),
        (Active, 0.0),
        (Failsafe, 1.0),
    ];
    beats.extend(std::iter::repeat_n(
        (Active, 1.0),
        STEADY_HEARTBEATS as usize,
    ));
    let sent = beats.len();
    let peer = controller(bus.clone(), beats);
    let (mut published, mut speeds) = (0usize, 0usize);
    let mut warm_ups = 0usize;
    let mut node = node();
    let before = Instant::now();
    let armed = arm(
        &mut emulator,
        &mut node,
        Duration::from_millis(2),
        Duration::from_secs(5),
        &mut |f| {
            published += usize::from(f.id().raw() == 0x200);
            speeds += usize::from(f.id().raw() == u32::from(suspension_dbc::VehicleSpeed::ID));
        },
        &mut |_| warm_ups += 1,
    )
    .unwrap();
    peer.join().unwrap();
    assert_eq!(armed.controller_failsafe_entries, 1);
    assert_eq!(armed.controller_overruns, 7);
    assert!(published >= sent, "{published} sets for {sent} heartbeats");
    assert!(warm_ups >= sent);
    // The status frames go out as on the road, every 20 ms (ten 2 ms cycles): the
    // controller has the speed before the road starts.
    assert!(
        speeds >= published / 10 && speeds > 0,
        "{speeds} VEHICLE_SPEED frames in {published} sets"
    );
    // The road has not started: its clock is at 0.
    assert_eq!(node.sim().steps(), 0);
    assert!(!node.standing());
    // The road's first set is due a period after arming's last, on arming's grid.
    let due = armed
        .next_set_at
        .expect("a steady run says when the next set is due");
    let grid = Duration::from_millis(2) * published as u32;
    assert!(
        due >= before + grid && due < before + grid + Duration::from_secs(1),
        "next set {:?} after the start for {published} sets",
        due - before
    );
}

#[test]
fn no_controller_is_a_clear_timeout() {
    let bus = InProcessBus::new();
    let mut emulator = bus.port();
    let error = arm(
        &mut emulator,
        &mut node(),
        Duration::from_millis(2),
        Duration::from_millis(100),
        &mut |_| {},
        &mut |_| {},
    )
    .unwrap_err();
    assert!(matches!(error, ArmError::Timeout(_)));
    assert!(
        error
            .to_string()
            .starts_with("no controller in control within 100ms"),
        "{error}"
    );
}

/// A controller that answers each SENSOR set with a force command (`seat` N at the seat,
/// nothing at the corners) and an ACTIVE heartbeat, `sets` times.
fn commanding_controller(bus: InProcessBus, sets: usize, seat: f64) -> std::thread::JoinHandle<()> {
    let mut port = bus.port();
    std::thread::spawn(move || {
        let (mut hb_e2e, mut corners_e2e, mut seat_e2e) =
            (E2eSender::new(), E2eSender::new(), E2eSender::new());
        for _ in 0..sets {
            wait_for(&mut port, 0x210);
            let mut corners = SuspCmdCorners::new();
            corners.set_cmd_mode_value(suspension_dbc::CmdMode::Force);
            corners_e2e.protect(SuspCmdCorners::SPEC, corners.bytes_mut());
            let mut seat_frame = SuspCmdSeat::new();
            seat_frame.set_cmd_force_seat(seat).unwrap();
            seat_e2e.protect(SuspCmdSeat::SPEC, seat_frame.bytes_mut());
            let hb = heartbeat(&mut hb_e2e, SuspdState::Active, 0.0);
            for f in [corners.to_frame(), seat_frame.to_frame(), hb] {
                if port.send(&f).is_err() {
                    return;
                }
            }
        }
    })
}

#[test]
fn the_standing_car_answers_commands_its_sensors_are_fresh_and_the_road_starts_with_it() {
    let bus = InProcessBus::new();
    let mut emulator = bus.port();
    let sets = STEADY_HEARTBEATS as usize;
    let peer = commanding_controller(bus.clone(), sets, 500.0);
    let mut node = node().with_measurements(Measurements::Sensor);
    let mut hub_readings = Vec::new();
    arm(
        &mut emulator,
        &mut node,
        Duration::from_millis(2),
        Duration::from_secs(5),
        &mut |f| {
            if f.id().raw() == 0x211 {
                // The four accelerations, without the counter and checksum.
                let mut bytes = [0u8; 8];
                bytes[..f.data().len()].copy_from_slice(f.data());
                let bits = u64::from_le_bytes(bytes);
                hub_readings.push(bits & ((1 << 52) - 1));
            }
        },
        &mut |_| {},
    )
    .unwrap();
    peer.join().unwrap();
    // A car held still re-published one noisy reading: every set the same.
    let mut distinct = hub_readings.clone();
    distinct.sort_unstable();
    distinct.dedup();
    assert!(
        2 * distinct.len() > hub_readings.len(),
        "{} distinct hub readings in {} sets",
        distinct.len(),
        hub_readings.len()
    );
    // The road's car is the standing one: the seat force it was commanded is in its
    // actuator and has moved the seat; the road's clock has not started.
    let sim = node.sim();
    assert_eq!(sim.steps(), 0);
    assert!(
        sim.actuators().forces()[4] > 0.0,
        "{:?}",
        sim.actuators().forces()
    );
    assert!(
        sim.state()[plant_emulator::model::SEAT].abs() > 1e-9,
        "{:?}",
        sim.state()
    );
    assert_eq!(sim.watchdog(), plant_emulator::actuator::Watchdog::Ok);
}

/// The sensor readings of the road's first `sets` cycles after the car stood `stood`
/// cycles: each frame's id and raw signal values, its E2E counter and checksum left out (they
/// count the standing sets too).
fn road_sensor_readings(stood: usize, sets: usize) -> Vec<(u32, Vec<i64>)> {
    let mut node = node().with_measurements(Measurements::Sensor);
    node.begin_standing();
    for _ in 0..stood {
        let _ = node.measurement_frames().count();
        node.advance();
    }
    node.end_standing();
    let mut readings = Vec::new();
    for _ in 0..sets {
        for frame in node.measurement_frames() {
            let id = frame.id().raw();
            let spec = suspension_dbc::MESSAGES
                .iter()
                .find(|m| u32::from(m.id) == id)
                .unwrap();
            let values = spec
                .signals
                .iter()
                .enumerate()
                .filter(|(i, s)| *i != spec.counter_index && s.name != "CHECKSUM")
                .map(|(_, s)| s.raw(frame.data()))
                .collect();
            readings.push((id, values));
        }
        node.advance();
    }
    readings
}

#[test]
fn the_road_reads_the_same_sensors_however_long_the_car_stood() {
    // Arming takes as many cycles as the controller needs: the seed's readings on the road
    // must not depend on it, or two real-time runs of one seed ride different noise.
    let never = road_sensor_readings(0, 200);
    assert!(never.len() >= 200 * 4, "{} frames", never.len());
    for stood in [1, 7, 250] {
        let after = road_sensor_readings(stood, 200);
        let first_difference = never.iter().zip(&after).position(|(a, b)| a != b);
        assert_eq!(first_difference, None, "after standing {stood} cycles");
        assert_eq!(after.len(), never.len());
    }
}

/// A SecOC controller: ACTIVE heartbeats for every STATE set, for `sets` sets, and, when
/// `answers`, the answer to every freshness request of the actuators.
fn secoc_controller(
    bus: InProcessBus,
    key: suspension_dbc::secoc::CommandKey,
    sets: usize,
    answers: bool,
) -> std::thread::JoinHandle<()> {
    let mut port = bus.port();
    std::thread::spawn(move || {
        let mut signer = suspension_dbc::secoc::CommandSigner::new(key, 1);
        let mut e2e = E2eSender::new();
        let mut seen = 0;
        while seen < sets {
            let Ok(Some(received)) = port.recv_timeout(Duration::from_millis(500)) else {
                return;
            };
            let Some(frame) = received.frame() else {
                continue;
            };
            let reply = if frame.id().raw() == 0x200 {
                seen += 1;
                Some(heartbeat(&mut e2e, SuspdState::Active, 0.0))
            } else if let Ok(request) = suspension_dbc::SecocSyncRequest::from_frame(frame) {
                answers
                    .then(|| signer.answer(&request).ok())
                    .flatten()
                    .map(|response| response.to_frame())
            } else {
                None
            };
            if reply.is_some_and(|f| port.send(&f).is_err()) {
                return;
            }
        }
    })
}

fn secoc_node(key: suspension_dbc::secoc::CommandKey) -> PlantNode {
    use plant_emulator::secured_commands::AuthenticatedCommands;
    use suspension_dbc::secoc::CommandVerifier;
    node().with_secoc(AuthenticatedCommands::new(
        CommandVerifier::new(key, 0),
        E2eConfig::default(),
    ))
}

#[test]
fn with_secoc_the_road_waits_for_the_actuators_window_too() {
    let key = suspension_dbc::secoc::CommandKey::new([7; 16]);
    // Steadily ACTIVE, but the actuators' request for a window is never answered: every
    // command would be refused, so the road does not start.
    let bus = InProcessBus::new();
    let mut emulator = bus.port();
    let peer = secoc_controller(bus.clone(), key.clone(), 60, false);
    let mut unanswered = secoc_node(key.clone());
    let error = arm(
        &mut emulator,
        &mut unanswered,
        Duration::from_millis(2),
        Duration::from_millis(100),
        &mut |_| {},
        &mut |_| {},
    )
    .unwrap_err();
    drop(emulator);
    peer.join().unwrap();
    assert!(matches!(error, ArmError::Timeout(_)), "{error}");
    assert!(!unanswered.takes_commands());
    // Answered: armed, with the window open.
    let bus = InProcessBus::new();
    let mut emulator = bus.port();
    let peer = secoc_controller(bus.clone(), key.clone(), 60, true);
    let mut node = secoc_node(key);
    arm(
        &mut emulator,
        &mut node,
        Duration::from_millis(2),
        Duration::from_secs(5),
        &mut |_| {},
        &mut |_| {},
    )
    .unwrap();
    drop(emulator);
    peer.join().unwrap();
    assert!(node.takes_commands());
}
