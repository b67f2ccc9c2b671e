//! The control core on the SENSOR group through the observer, driving the emulator's car in
//! lockstep in one process: it takes control from the car's sensors, bridges a set missing
//! a frame for at most two cycles, goes to failsafe when the group falls silent, and stays
//! waiting on the STATE group.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use canbus::CanFrame;
use plant_emulator::node::{Measurements, PlantNode};
use plant_emulator::road::{Drive, RoadSpec};
use plant_emulator::sensor_faults::FaultPlan;
use plant_emulator::sensor_noise::{SensorModel, SensorNoise};
use plant_emulator::sim::Simulation;
use plant_emulator::{Car, CarParams};
use suspd::controller::{ControllerCore, CoreConfig, DaemonState, MAX_BRIDGED_CYCLES};
use suspd::frames::FaultKind;
use suspd::laws::{build, LawConfig, LawName};
use suspd::observer::{Observer, ObserverConfig};
use suspd::Vehicle;
use suspension_dbc::Message;

const DT: f64 = 0.002;

fn plant(measurements: Measurements, seconds: f64) -> PlantNode {
    let params = CarParams::default();
    let g = &params.geometry;
    let road = RoadSpec::Iso8608('C')
        .build(
            Drive {
                speed: 20.0,
                duration: seconds,
                seed: 1,
            },
            g.cg_to_front_axle + g.cg_to_rear_axle,
        )
        .unwrap();
    PlantNode::new(
        Simulation::new(Car::new(params), road),
        2,
        true,
        Default::default(),
    )
    .with_measurements(measurements)
}

fn core() -> ControllerCore {
    let vehicle = Vehicle::default();
    let law = build(LawName::AnfsmcEqFixed, &LawConfig::default(), &vehicle, DT).unwrap();
    let observer = Observer::new(&ObserverConfig::default(), &vehicle, DT).unwrap();
    ControllerCore::new(law, CoreConfig::default()).with_observer(observer)
}

/// One lockstep cycle; `keep` says which of the plant's frames reach the core.
fn cycle(
    plant: &mut PlantNode,
    core: &mut ControllerCore,
    keep: impl Fn(&CanFrame) -> bool,
) -> suspd::controller::CycleOutput {
    for frame in plant.measurement_frames().filter(|f| keep(f)) {
        core.on_frame(&frame);
    }
    let out = core.cycle(DT);
    for frame in &out.command_frames {
        plant.on_frame(frame);
    }
    plant.advance();
    out
}

#[test]
fn the_core_takes_control_from_the_sensors_and_moves_the_actuators() {
    let mut plant = plant(Measurements::Sensor, 4.0);
    let mut core = core();
    let mut peak: f64 = 0.0;
    for k in 0..2000 {
        let out = cycle(&mut plant, &mut core, |_| true);
        assert_eq!(out.state, DaemonState::Active, "cycle {k}");
        peak = out.command.corners.iter().fold(peak, |m, f| m.max(f.abs()));
    }
    assert!(peak > 100.0, "peak corner force {peak} N");
    assert_eq!(core.failsafe_entries(), 0);
    assert_eq!(core.bridged_cycles(), 0);
    assert!(plant.metrics().force_peak > 100.0);
}

#[test]
fn a_set_missing_a_frame_is_bridged_for_two_cycles_then_the_loop_fails_safe() {
    let mut plant = plant(Measurements::Sensor, 4.0);
    let mut core = core();
    for _ in 0..600 {
        cycle(&mut plant, &mut core, |_| true);
    }
    // The hub-acceleration frame (0x211) stops: two cycles are predicted through and still
    // count as cycles with a set; from the third the sets are stale, and after the sensor
    // timeout (3 cycles) the core is in failsafe.
    let hubs_lost = |f: &CanFrame| f.id().raw() != 0x211;
    let mut states = Vec::new();
    for _ in 0..(MAX_BRIDGED_CYCLES + 4) {
        let out = cycle(&mut plant, &mut core, hubs_lost);
        states.push((out.state, out.fresh));
    }
    assert_eq!(core.bridged_cycles(), u64::from(MAX_BRIDGED_CYCLES));
    assert_eq!(
        states,
        [
            (DaemonState::Active, true),
            (DaemonState::Active, true),
            (DaemonState::Active, false),
            (DaemonState::Active, false),
            (DaemonState::Failsafe, false),
            (DaemonState::Failsafe, false),
        ]
    );
}

#[test]
fn one_frame_lost_now_and_then_is_bridged_and_never_costs_control() {
    let mut plant = plant(Measurements::Sensor, 4.0);
    let mut core = core();
    for k in 0..1500u32 {
        let out = cycle(&mut plant, &mut core, |f| {
            !(k % 50 == 25 && f.id().raw() == 0x210)
        });
        assert_eq!(out.state, DaemonState::Active, "cycle {k}");
    }
    assert_eq!(core.bridged_cycles(), 30);
}

#[test]
fn silence_of_the_whole_group_means_failsafe_within_three_cycles() {
    let mut plant = plant(Measurements::Sensor, 4.0);
    let mut core = core();
    for _ in 0..600 {
        cycle(&mut plant, &mut core, |_| true);
    }
    let states: Vec<DaemonState> = (0..4)
        .map(|_| cycle(&mut plant, &mut core, |_| false).state)
        .collect();
    assert_eq!(
        states,
        [
            DaemonState::Active,
            DaemonState::Active,
            DaemonState::Failsafe,
            DaemonState::Failsafe
        ]
    );
    assert_eq!(core.bridged_cycles(), 0, "silence is never bridged");
}

#[test]
fn on_the_state_group_a_sensor_core_stays_waiting_and_commands_nothing() {
    let mut plant = plant(Measurements::State, 1.0);
    let mut core = core();
    for _ in 0..200 {
        let out = cycle(&mut plant, &mut core, |_| true);
        assert_eq!(out.state, DaemonState::WaitingForSensors);
        assert_eq!(out.command.corners, [0.0; 4]);
    }
}

#[test]
fn sets_arriving_late_or_in_bursts_keep_control_and_flag_no_sensor() {
    // Each pattern holds some sets back and delivers them with a later cycle's: a set late
    // by a period now and then; a UDP bridge delivering two sets every second cycle; and
    // suspd itself stalled for four periods now and then (no cycle runs while the car
    // moves on, then four sets at once). The observer takes every set at its own period
    // (its counter says which), so the estimate never falls behind the car.
    type Pattern = (&'static str, fn(u32) -> bool, fn(u32) -> bool);
    let patterns: [Pattern; 3] = [
        ("one set in 50 a period late", |k| k % 50 == 25, |_| true),
        ("two sets every second cycle", |k| k % 2 == 0, |_| true),
        (
            "suspd stalled 4 periods in 500",
            |k| k % 500 < 4,
            |k| k % 500 >= 4,
        ),
    ];
    let undisturbed = {
        let mut plant = plant(Measurements::Sensor, 10.0);
        let mut core = core();
        for _ in 0..5000 {
            cycle(&mut plant, &mut core, |_| true);
        }
        plant.metrics()
    };
    for (name, held_back, runs) in patterns {
        let mut plant = plant(Measurements::Sensor, 10.0);
        let mut core = core();
        let mut held: Vec<CanFrame> = Vec::new();
        for k in 0..5000u32 {
            let frames: Vec<CanFrame> = plant.measurement_frames().collect();
            let disturbed = k > 600;
            if disturbed && held_back(k) {
                held.extend(frames);
            } else {
                for frame in held.drain(..).chain(frames) {
                    core.on_frame(&frame);
                }
            }
            if !disturbed || runs(k) {
                let out = core.cycle(DT);
                for frame in &out.command_frames {
                    plant.on_frame(frame);
                }
                if disturbed {
                    assert_eq!(out.state, DaemonState::Active, "{name}: cycle {k}");
                }
            }
            plant.advance();
        }
        assert_eq!(core.failsafe_entries(), 0, "{name}");
        assert_eq!(core.faults().get(FaultKind::SensorFlagged), 0, "{name}");
        let m = plant.metrics();
        for (ours, theirs, figure) in [
            (m.seat.rms_acc, undisturbed.seat.rms_acc, "seat acc"),
            (m.heave.rms_acc, undisturbed.heave.rms_acc, "heave acc"),
            (m.pitch.rms_acc, undisturbed.pitch.rms_acc, "pitch acc"),
            (m.roll.rms_acc, undisturbed.roll.rms_acc, "roll acc"),
        ] {
            eprintln!("{name}: {figure} {:+.2} %", 100.0 * (ours / theirs - 1.0));
            assert!(
                (ours / theirs - 1.0).abs() < 0.05,
                "{name}: {figure} {ours} vs {theirs}"
            );
        }
    }
}

#[test]
fn a_sensor_its_test_flags_is_counted_and_reported_on_the_bus() {
    let params = CarParams::default();
    let fault = "ride_fl:gain@3".parse().unwrap();
    let sensors = SensorModel::new(
        &params.sensors,
        SensorNoise::On,
        FaultPlan::new(vec![fault]),
    );
    let mut plant = plant(Measurements::Sensor, 5.0).with_sensor_model(sensors);
    let mut core = core();
    let mut reported = 0.0f64;
    for _ in 0..2500 {
        let out = cycle(&mut plant, &mut core, |_| true);
        for frame in out.status_frames.iter().flatten() {
            if let Ok(Message::SuspdFaultCounts(fc)) = Message::from_frame(frame) {
                if fc.fault_kind_value() == Some(suspension_dbc::FaultKind::SensorFlagged) {
                    reported = reported.max(fc.fault_count_sensor_flagged().unwrap());
                }
            }
        }
    }
    let counted = core.faults().get(FaultKind::SensorFlagged);
    assert!(counted >= 1, "the faulty ride height was not flagged");
    assert!(
        core.observer().unwrap().flag_counts()[0] >= 1,
        "flagged as itself"
    );
    assert_eq!(reported, counted as f64, "FAULT_COUNTS carries the count");
}

#[test]
fn vehicle_speed_frames_choose_the_observers_gains_and_their_silence_the_fallback() {
    use suspd::controller::{SpeedSource, SPEED_TIMEOUT_PERIODS};
    let mut plant = plant(Measurements::Sensor, 4.0).with_vehicle_speed(30.0);
    let mut core = core();
    assert_eq!(
        core.observer().unwrap().design_speed(),
        20.0,
        "the fallback"
    );
    // A damaged frame is counted and changes nothing.
    let mut bad = plant.vehicle_speed_frame().data().to_vec();
    bad[0] ^= 0x01;
    let bad = CanFrame::new(
        canbus::CanId::Standard(suspension_dbc::VehicleSpeed::ID),
        &bad,
    )
    .unwrap();
    core.on_frame(&bad);
    assert_eq!(core.faults().get(FaultKind::BadCrc), 1);
    assert_eq!(core.observer().unwrap().design_speed(), 20.0);
    core.on_frame(&plant.vehicle_speed_frame());
    assert_eq!(core.observer().unwrap().design_speed(), 30.0);
    assert_eq!(core.take_speed_change(), Some(SpeedSource::Bus(30.0)));
    // The frames stop: the configured speed after five status periods, said once.
    let limit = SPEED_TIMEOUT_PERIODS * CoreConfig::default().status_period_cycles;
    for k in 1..=limit + 20 {
        cycle(&mut plant, &mut core, |_| true);
        let change = core.take_speed_change();
        if k == limit {
            assert_eq!(change, Some(SpeedSource::Fallback(20.0)), "cycle {k}");
            assert_eq!(core.observer().unwrap().design_speed(), 20.0);
        } else {
            assert_eq!(change, None, "cycle {k}");
        }
    }
}

#[test]
fn a_gap_of_fifty_sets_costs_the_gap_and_the_recovery_run_and_flags_no_sensor() {
    // 100 ms of sets missing a frame (a bad CRC on each, say), then whole sets again: the
    // estimate is predicted through the 50 periods the counter's residue and suspd's own
    // count agree on, the innovation tests wait out the filter's return, and the loop is
    // back in control after the recovery run. A 5-period residue (50 mod 15) predicted as 5
    // periods flagged healthy sensors and held failsafe for over a second.
    let mut plant = plant(Measurements::Sensor, 4.0);
    let mut core = core();
    for _ in 0..600 {
        cycle(&mut plant, &mut core, |_| true);
    }
    for _ in 0..50 {
        cycle(&mut plant, &mut core, |f| f.id().raw() != 0x210);
    }
    let recovery = CoreConfig::default().recovery_cycles as usize;
    let states: Vec<DaemonState> = (0..600)
        .map(|_| cycle(&mut plant, &mut core, |_| true).state)
        .collect();
    let back = states
        .iter()
        .position(|s| *s == DaemonState::Active)
        .expect("back in control");
    assert!(back <= recovery + 2, "active again after {back} cycles");
    assert!(states[back..].iter().all(|s| *s == DaemonState::Active));
    assert_eq!(core.faults().get(FaultKind::SensorFlagged), 0);
    assert_eq!(core.failsafe_entries(), 1);
}
