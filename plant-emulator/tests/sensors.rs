//! The SENSOR group: what the chassis sensors read is the model's own motion, and it goes on
//! the wire within one resolution step of each signal (ideal sensors; noise and faults are in
//! `sensor_noise`).

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use plant_emulator::model::{DOF, HEAVE, PITCH, ROLL, SEAT};
use plant_emulator::node::{Measurements, PlantNode};
use plant_emulator::road::{Drive, RoadSpec};
use plant_emulator::sensor_faults::FaultPlan;
use plant_emulator::sensor_noise::{SensorModel, SensorNoise};
use plant_emulator::sensors::{sense, Sensed};
use plant_emulator::sim::Simulation;
use plant_emulator::{Car, CarParams};
use suspension_dbc::{Message, SensorGroup};

/// The car 0.1 s after rolling onto a 5 cm step: everything moves.
fn moving_car() -> Simulation {
    let params = CarParams::default();
    let g = &params.geometry;
    let road = RoadSpec::Step {
        height: 0.05,
        at: 0.05,
    }
    .build(
        Drive {
            speed: 20.0,
            duration: 1.0,
            seed: 1,
        },
        g.cg_to_front_axle + g.cg_to_rear_axle,
    )
    .unwrap();
    let mut sim = Simulation::new(Car::new(params), road);
    sim.run_until(0.15);
    sim
}

#[test]
fn accelerations_are_the_rate_of_change_of_the_velocities() {
    let mut sim = moving_car();
    let before = sense(&sim);
    let v0 = *sim.state();
    let h = sim.dt();
    sim.step();
    let after = sense(&sim);
    let v1 = *sim.state();
    // Trapezoid over one 1 ms step: (v1 - v0) / h against the mean of the two samples.
    let check = |name: &str, i: usize, a0: f64, a1: f64| {
        let rate = (v1[DOF + i] - v0[DOF + i]) / h;
        let mean = 0.5 * (a0 + a1);
        assert!(
            (rate - mean).abs() <= 0.02 * rate.abs().max(1.0),
            "{name}: velocity change {rate} m/s² per step, sensors {mean}"
        );
    };
    assert!(before.body_accel.abs() > 0.1, "the body is accelerating");
    for w in 0..4 {
        check("hub", w, before.hub_accel[w], after.hub_accel[w]);
    }
    check("body", HEAVE, before.body_accel, after.body_accel);
    check("seat", SEAT, before.seat_accel, after.seat_accel);
    assert_eq!(before.pitch_rate, v0[DOF + PITCH]);
    assert_eq!(before.roll_rate, v0[DOF + ROLL]);
    assert!(before.deflection.iter().any(|d| d.abs() > 1e-3));
}

#[test]
fn sensor_frames_carry_the_sensors_within_one_resolution_step() {
    let sim = moving_car();
    let expected: Sensed = sense(&sim);
    let ideal = SensorModel::new(
        &sim.car().params().sensors,
        SensorNoise::Off,
        FaultPlan::default(),
    );
    let mut node = PlantNode::new(sim, 2, false, Default::default())
        .with_sensor_model(ideal)
        .with_measurements(Measurements::Sensor);
    let frames: Vec<_> = node.measurement_frames().collect();
    let ids: Vec<u32> = frames.iter().map(|f| f.id().raw()).collect();
    assert_eq!(ids, [0x210, 0x211, 0x212, 0x213]);
    let close = |name: &str, got: f64, want: f64, step: f64| {
        assert!(
            (got - want).abs() <= step * 0.5001,
            "{name}: {got} on the wire, {want} sensed"
        );
    };
    for f in &frames {
        match Message::from_frame(f).unwrap() {
            Message::SensorRideHeight(m) => {
                close(
                    "deflection FL",
                    m.susp_deflection_fl(),
                    expected.deflection[0],
                    1e-4,
                );
                close(
                    "deflection RR",
                    m.susp_deflection_rr(),
                    expected.deflection[3],
                    1e-4,
                );
            }
            Message::SensorHubAccel(m) => {
                close("hub FL", m.hub_accel_fl(), expected.hub_accel[0], 0.05);
                close("hub RR", m.hub_accel_rr(), expected.hub_accel[3], 0.05);
            }
            Message::SensorBodyMotion(m) => {
                close("body", m.body_vert_accel(), expected.body_accel, 0.005);
                close(
                    "pitch rate",
                    m.body_pitch_rate_meas(),
                    expected.pitch_rate,
                    0.001,
                );
                close(
                    "roll rate",
                    m.body_roll_rate_meas(),
                    expected.roll_rate,
                    0.001,
                );
                close("seat", m.seat_accel(), expected.seat_accel, 0.005);
            }
            Message::SensorSeat(m) => {
                close(
                    "seat deflection",
                    m.seat_deflection(),
                    expected.seat_deflection,
                    1e-4,
                );
            }
            other => panic!("not a SENSOR frame: {other:?}"),
        }
    }
    let Message::EmuStatus(status) = Message::from_frame(&node.status_frame(false)).unwrap() else {
        panic!("not the status frame")
    };
    assert_eq!(status.sensor_group_value(), Some(SensorGroup::Sensor));
}
