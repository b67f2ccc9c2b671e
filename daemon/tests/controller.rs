//! The control core cycle by cycle: waiting → active → failsafe → active, fault counting by
//! kind, heartbeat and fault-counter frames, the final zero-force command.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use suspd::controller::{ControllerCore, CoreConfig, DaemonState};
use suspd::frames::FaultKind;
use suspd::laws::{build, LawConfig, LawName};
use suspd::Vehicle;
use suspension_dbc::e2e::{checksum, E2eSender};
use suspension_dbc::{
    Message, StateBodyPos, StateBodyVel, StateWheelPos, StateWheelVel, SuspdFaultCounts, SuspdState,
};

const DT: f64 = 0.002;

/// The four STATE frames of one step, body heaved by `heave`.
struct Chassis {
    senders: [E2eSender; 4],
}

impl Chassis {
    fn new() -> Self {
        Chassis {
            senders: Default::default(),
        }
    }

    fn set(&mut self, heave: f64) -> Vec<(u16, [u8; 8])> {
        let mut pos = StateBodyPos::new();
        pos.set_body_heave(heave)
            .unwrap()
            .set_seat_heave(heave)
            .unwrap();
        let mut vel = StateBodyVel::new();
        vel.set_body_heave_rate(0.1).unwrap();
        let mut wheels = StateWheelPos::new();
        let mut rates = StateWheelVel::new();
        self.senders[0].protect(StateBodyPos::SPEC, pos.bytes_mut());
        self.senders[1].protect(StateBodyVel::SPEC, vel.bytes_mut());
        self.senders[2].protect(StateWheelPos::SPEC, wheels.bytes_mut());
        self.senders[3].protect(StateWheelVel::SPEC, rates.bytes_mut());
        vec![
            (StateBodyPos::ID, *pos.bytes()),
            (StateBodyVel::ID, *vel.bytes()),
            (StateWheelPos::ID, *wheels.bytes()),
            (StateWheelVel::ID, *rates.bytes()),
        ]
    }
}

fn core(config: CoreConfig) -> ControllerCore {
    ControllerCore::new(
        build(
            LawName::Anfsmc,
            &LawConfig::default(),
            &Vehicle::default(),
            DT,
        )
        .unwrap(),
        config,
    )
}

fn feed(core: &mut ControllerCore, frames: &[(u16, [u8; 8])]) {
    for (id, data) in frames {
        core.on_frame(*id, data);
    }
}

#[test]
fn waits_then_runs_then_fails_safe_and_recovers_after_a_run_of_good_cycles() {
    let config = CoreConfig {
        sensor_timeout_cycles: 3,
        recovery_cycles: 5,
        ..CoreConfig::default()
    };
    let mut core = core(config);
    let mut chassis = Chassis::new();
    let out = core.cycle(DT);
    assert_eq!(out.state, DaemonState::WaitingForSensors);
    assert_eq!(out.command, suspd::Command::ZERO_FORCE);
    feed(&mut core, &chassis.set(0.05));
    let out = core.cycle(DT);
    assert_eq!(out.state, DaemonState::Active);
    assert!(
        out.command.corners.iter().any(|f| f.abs() > 1.0),
        "the law acts on a heaved body"
    );
    // Two stale cycles: still active; the third: failsafe, zero force.
    assert_eq!(core.cycle(DT).state, DaemonState::Active);
    assert_eq!(core.cycle(DT).state, DaemonState::Active);
    let out = core.cycle(DT);
    assert_eq!(out.state, DaemonState::Failsafe);
    assert_eq!(out.command, suspd::Command::ZERO_FORCE);
    assert_eq!(core.failsafe_entries(), 1);
    assert_eq!(core.faults().get(FaultKind::SensorTimeout), 3);
    // Four good cycles are not enough; the fifth returns to active.
    for _ in 0..4 {
        feed(&mut core, &chassis.set(0.05));
        let out = core.cycle(DT);
        assert_eq!(out.state, DaemonState::Failsafe);
        assert_eq!(out.command, suspd::Command::ZERO_FORCE);
    }
    feed(&mut core, &chassis.set(0.05));
    assert_eq!(core.cycle(DT).state, DaemonState::Active);
}

#[test]
fn every_rejected_frame_is_counted_by_kind() {
    let mut core = core(CoreConfig::default());
    let mut chassis = Chassis::new();
    feed(&mut core, &chassis.set(0.0));
    let good = chassis.set(0.01);
    let (id, data) = good[0];
    // Bad CRC.
    let mut bad = data;
    bad[0] ^= 0x01;
    core.on_frame(id, &bad);
    // Wrong length.
    core.on_frame(id, &data[..7]);
    // The good frame, then the same again: a repeated counter.
    core.on_frame(id, &data);
    core.on_frame(id, &data);
    // A jump: skip five frames of this message.
    let mut later = Vec::new();
    for _ in 0..6 {
        later = chassis.set(0.01);
    }
    core.on_frame(later[0].0, &later[0].1);
    // Out of range: a heave rate beyond the DBC's ±4 m/s but within the raw field, with a
    // right checksum and the next counter of its message (the first set used counter 0).
    let spec = StateBodyVel::SPEC;
    let mut out_of_range = StateBodyVel::new();
    spec.signal("BODY_HEAVE_RATE")
        .unwrap()
        .set_raw_unchecked(out_of_range.bytes_mut(), 4090);
    let mut sender = E2eSender::new();
    sender.protect(spec, &mut [0; 8]);
    sender.protect(spec, out_of_range.bytes_mut());
    core.on_frame(StateBodyVel::ID, out_of_range.bytes());
    // Unknown id.
    core.on_frame(0x7AB, &[0; 8]);
    let f = core.faults();
    assert_eq!(f.get(FaultKind::BadCrc), 1);
    assert_eq!(f.get(FaultKind::BadLength), 1);
    assert_eq!(f.get(FaultKind::CounterRepeat), 1);
    assert_eq!(f.get(FaultKind::CounterJump), 1);
    assert_eq!(f.get(FaultKind::OutOfRange), 1);
    assert_eq!(f.get(FaultKind::UnknownId), 1);
    // The checksum the test put on the out-of-range frame was right: it was the range check.
    assert_eq!(
        out_of_range.bytes()[7],
        checksum(spec, out_of_range.bytes())
    );
}

#[test]
fn heartbeat_and_fault_counters_report_state_and_counts() {
    let mut core = core(CoreConfig {
        status_period_cycles: 1,
        ..CoreConfig::default()
    });
    let mut chassis = Chassis::new();
    let mut bad = chassis.set(0.0)[0].1;
    bad[1] ^= 0x80;
    core.on_frame(StateBodyPos::ID, &bad);
    feed(&mut core, &chassis.set(0.0));
    let out = core.cycle(DT);
    let [hb, fc] = out.status_frames.unwrap();
    let Message::SuspdHeartbeat(hb) = Message::decode(hb.id().raw() as u16, hb.data()).unwrap()
    else {
        panic!()
    };
    assert_eq!(hb.suspd_state_value(), Some(SuspdState::Active));
    assert_eq!(
        hb.control_law_value(),
        Some(suspension_dbc::ControlLaw::Anfsmc)
    );
    assert_eq!(hb.active_faults() as u32 & 1, 1, "bad CRC seen this period");
    let Message::SuspdFaultCounts(fc) = Message::decode(fc.id().raw() as u16, fc.data()).unwrap()
    else {
        panic!()
    };
    assert_eq!(
        fc.fault_kind_value(),
        Some(suspension_dbc::FaultKind::BadCrc)
    );
    assert_eq!(fc.fault_count_bad_crc(), Some(1.0));
    // The next status frame carries the next kind.
    let [_, next] = core.cycle(DT).status_frames.unwrap();
    let next = SuspdFaultCounts::decode(next.data()).unwrap();
    assert_eq!(
        next.fault_kind_value(),
        Some(suspension_dbc::FaultKind::BadLength)
    );
}

#[test]
fn shutdown_sends_zero_force() {
    let mut core = core(CoreConfig::default());
    let frames = core.shutdown();
    assert_eq!(core.state(), DaemonState::Shutdown);
    let Message::SuspCmdCorners(c) =
        Message::decode(frames[0].id().raw() as u16, frames[0].data()).unwrap()
    else {
        panic!()
    };
    assert_eq!(c.cmd_mode_value(), Some(suspension_dbc::CmdMode::Force));
    assert_eq!(
        [
            c.cmd_force_fl(),
            c.cmd_force_fr(),
            c.cmd_force_rl(),
            c.cmd_force_rr()
        ],
        [Some(0.0); 4]
    );
}
