//! The control core cycle by cycle: waiting → active → failsafe → active, fault counting by
//! kind, heartbeat and fault-counter frames, the final zero-force command.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use canbus::{BusEvent, CanFault, CanFrame, CanId, FaultClass};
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

    fn set(&mut self, heave: f64) -> Vec<CanFrame> {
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
            pos.to_frame(),
            vel.to_frame(),
            wheels.to_frame(),
            rates.to_frame(),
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

fn feed(core: &mut ControllerCore, frames: &[CanFrame]) {
    for frame in frames {
        core.on_frame(frame);
    }
}

fn standard(id: u16, data: &[u8]) -> CanFrame {
    CanFrame::new(CanId::Standard(id), data).unwrap()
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
    assert_eq!(core.failsafe_exits(), 0);
    feed(&mut core, &chassis.set(0.05));
    assert_eq!(core.cycle(DT).state, DaemonState::Active);
    assert_eq!(core.failsafe_exits(), 1);
}

#[test]
fn sets_in_pairs_recover_from_failsafe_after_the_run_and_a_silence_starts_the_run_again() {
    let config = CoreConfig {
        sensor_timeout_cycles: 3,
        recovery_cycles: 25,
        ..CoreConfig::default()
    };
    let mut core = core(config);
    let mut chassis = Chassis::new();
    feed(&mut core, &chassis.set(0.01));
    core.cycle(DT);
    for _ in 0..3 {
        core.cycle(DT);
    }
    assert_eq!(core.state(), DaemonState::Failsafe);
    // Two sets every other cycle: 24 cycles with sets are not the run, the 25th is.
    let pairs = |core: &mut ControllerCore, chassis: &mut Chassis, with_sets: u32| {
        for _ in 0..with_sets {
            assert_eq!(core.cycle(DT).state, DaemonState::Failsafe);
            feed(core, &chassis.set(0.01));
            feed(core, &chassis.set(0.01));
            let state = core.cycle(DT).state;
            if state == DaemonState::Active {
                return true;
            }
        }
        false
    };
    assert!(!pairs(&mut core, &mut chassis, 12));
    // Three cycles without a set: silence, the run starts again.
    for _ in 0..3 {
        assert_eq!(core.cycle(DT).state, DaemonState::Failsafe);
    }
    assert!(!pairs(&mut core, &mut chassis, 24));
    assert!(pairs(&mut core, &mut chassis, 1));
    assert_eq!(core.failsafe_exits(), 1);
}

#[test]
fn every_rejected_frame_is_counted_by_kind() {
    let mut core = core(CoreConfig::default());
    let mut chassis = Chassis::new();
    feed(&mut core, &chassis.set(0.0));
    let good = chassis.set(0.01);
    let (id, data) = (StateBodyPos::ID, good[0].data());
    // Bad CRC.
    let mut bad = data.to_vec();
    bad[0] ^= 0x01;
    core.on_frame(&standard(id, &bad));
    // Wrong length.
    core.on_frame(&standard(id, &data[..7]));
    // The good frame, then the same again: a repeated counter.
    core.on_frame(&good[0]);
    core.on_frame(&good[0]);
    // A jump: skip five frames of this message.
    let mut later = Vec::new();
    for _ in 0..6 {
        later = chassis.set(0.01);
    }
    core.on_frame(&later[0]);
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
    core.on_frame(&out_of_range.to_frame());
    // Unknown id.
    core.on_frame(&standard(0x7AB, &[0; 8]));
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
    let mut bad = chassis.set(0.0)[0].data().to_vec();
    bad[1] ^= 0x80;
    core.on_frame(&standard(StateBodyPos::ID, &bad));
    feed(&mut core, &chassis.set(0.0));
    let out = core.cycle(DT);
    let [hb, fc] = out.status_frames.unwrap();
    let Message::SuspdHeartbeat(hb) = Message::from_frame(&hb).unwrap() else {
        panic!()
    };
    assert_eq!(hb.suspd_state_value(), Some(SuspdState::Active));
    assert_eq!(
        hb.control_law_value(),
        Some(suspension_dbc::ControlLaw::Anfsmc)
    );
    assert_eq!(hb.active_faults() as u32 & 1, 1, "bad CRC seen this period");
    let Message::SuspdFaultCounts(fc) = Message::from_frame(&fc).unwrap() else {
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
    let Message::SuspCmdCorners(c) = Message::from_frame(&frames[0]).unwrap() else {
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

/// A frame with another id or format but the payload of `genuine`.
fn aliases_of(genuine: &CanFrame) -> Vec<CanFrame> {
    let low = u32::from(genuine.id().raw() as u16);
    let data = genuine.data().try_into().unwrap();
    vec![
        CanFrame::from_payload(CanId::Extended(low), data),
        CanFrame::from_payload(CanId::Extended(0x1800_0000 | low), data),
        CanFrame::from_payload(CanId::Extended(0x0001_0000 | low), data),
        CanFrame::remote(genuine.id(), 8).unwrap(),
        CanFrame::remote(genuine.id(), 0).unwrap(),
    ]
}

#[test]
fn extended_and_remote_frames_on_our_ids_are_unknown_and_never_displace_genuine_ones() {
    let mut core = core(CoreConfig::default());
    let mut chassis = Chassis::new();
    // Aliases of every STATE frame and of an EMU_STATUS saying FINISHED.
    let mut status = suspension_dbc::EmuStatus::new();
    status.set_emu_run_state_value(suspension_dbc::EmuRunState::Finished);
    E2eSender::new().protect(suspension_dbc::EmuStatus::SPEC, status.bytes_mut());
    let set = chassis.set(0.3);
    let mut sent = 0;
    for genuine in set.iter().chain([&status.to_frame()]) {
        for alias in aliases_of(genuine) {
            core.on_frame(&alias);
            sent += 1;
        }
    }
    for _ in 0..5 {
        assert_eq!(core.cycle(DT).state, DaemonState::WaitingForSensors);
    }
    assert_eq!(core.faults().get(FaultKind::UnknownId), sent);
    // Aliases carrying the payloads of the next genuine set (same counters), first.
    let genuine = chassis.set(0.01);
    for frame in &genuine {
        for alias in aliases_of(frame) {
            core.on_frame(&alias);
        }
    }
    feed(&mut core, &genuine);
    let out = core.cycle(DT);
    assert_eq!(out.state, DaemonState::Active);
    assert!(out.fresh, "the genuine set completed");
    assert_eq!(core.faults().get(FaultKind::CounterRepeat), 0);
    assert_eq!(core.faults().get(FaultKind::BadCrc), 0);
    // The law acted on 0.01 m of heave, not the aliases' 0.3 m: compare with a twin core
    // fed the genuine set alone.
    let mut twin = self::core(CoreConfig::default());
    feed(&mut twin, &genuine);
    assert_eq!(twin.cycle(DT).command, out.command);
}

fn finished_status(sender: &mut E2eSender) -> CanFrame {
    let mut status = suspension_dbc::EmuStatus::new();
    status.set_emu_run_state_value(suspension_dbc::EmuRunState::Finished);
    sender.protect(suspension_dbc::EmuStatus::SPEC, status.bytes_mut());
    status.to_frame()
}

/// Runs the core into failsafe, then returns the cycle (counted from the first good set
/// after it) on which it was ACTIVE again, with `during` called once before the first good
/// set and on every cycle of the recovery.
fn recovery_cycles(
    mut during: impl FnMut(&mut ControllerCore, u32),
) -> (u32, suspd::controller::FaultCounters) {
    let config = CoreConfig {
        sensor_timeout_cycles: 3,
        recovery_cycles: 25,
        ..CoreConfig::default()
    };
    let mut core = core(config);
    let mut chassis = Chassis::new();
    feed(&mut core, &chassis.set(0.01));
    assert_eq!(core.cycle(DT).state, DaemonState::Active);
    for _ in 0..3 {
        core.cycle(DT);
    }
    assert_eq!(core.state(), DaemonState::Failsafe);
    for k in 1..=100 {
        during(&mut core, k);
        feed(&mut core, &chassis.set(0.01));
        if core.cycle(DT).state == DaemonState::Active {
            return (k, *core.faults());
        }
    }
    panic!("never recovered")
}

#[test]
fn emulator_status_cannot_shorten_the_recovery_run() {
    let (plain, _) = recovery_cycles(|_, _| {});
    assert_eq!(plain, 25);
    // A FINISHED status with a wrong CHECKSUM, on every recovery cycle: counted, ignored.
    let mut sender = E2eSender::new();
    let (with_bad, faults) = recovery_cycles(|core, _| {
        let mut bad = finished_status(&mut sender).data().to_vec();
        bad[7] ^= 0x5A;
        core.on_frame(&standard(suspension_dbc::EmuStatus::ID, &bad));
    });
    assert_eq!(with_bad, 25);
    assert_eq!(faults.get(FaultKind::BadCrc), 25);
    // A valid FINISHED status during failsafe does not park the core either.
    let mut sender = E2eSender::new();
    let (with_valid, faults) = recovery_cycles(|core, k| {
        if k % 5 == 1 {
            assert_eq!(
                core.on_frame(&finished_status(&mut sender)),
                suspd::frames::Verdict::Ignored
            );
        }
    });
    assert_eq!(with_valid, 25);
    assert_eq!(faults.get(FaultKind::BadCrc), 0);
    // Out of range (EMU_RUN_STATE 3) with a right checksum: counted as such.
    let mut sender = E2eSender::new();
    let (out_of_range, faults) = recovery_cycles(|core, k| {
        if k == 1 {
            let mut status = suspension_dbc::EmuStatus::new();
            let spec = suspension_dbc::EmuStatus::SPEC;
            spec.signal("EMU_RUN_STATE")
                .unwrap()
                .set_raw_unchecked(status.bytes_mut(), 3);
            sender.protect(spec, status.bytes_mut());
            core.on_frame(&status.to_frame());
        }
    });
    assert_eq!(out_of_range, 25);
    assert_eq!(faults.get(FaultKind::OutOfRange), 1);
}

#[test]
fn a_valid_finished_status_parks_an_active_core_without_a_fault() {
    let mut core = core(CoreConfig::default());
    let mut chassis = Chassis::new();
    feed(&mut core, &chassis.set(0.01));
    assert_eq!(core.cycle(DT).state, DaemonState::Active);
    core.on_frame(&finished_status(&mut E2eSender::new()));
    let out = core.cycle(DT);
    assert_eq!(out.state, DaemonState::WaitingForSensors);
    assert_eq!(out.command, suspd::Command::ZERO_FORCE);
    assert_eq!(core.failsafe_entries(), 0);
}

#[test]
fn error_frames_are_counted_by_class_and_bus_off_means_failsafe() {
    let mut core = core(CoreConfig::default());
    let mut chassis = Chassis::new();
    feed(&mut core, &chassis.set(0.01));
    assert_eq!(core.cycle(DT).state, DaemonState::Active);
    // Controller status in data byte 1: TX error passive, then RX warning level.
    let by_kind = [
        (CanFault::from_class(FaultClass::NoAck), FaultKind::NoAck),
        (
            CanFault::new(0x004, [0, 0x20, 0, 0, 0, 0, 0, 0]),
            FaultKind::ErrorPassive,
        ),
        (
            CanFault::new(0x004, [0, 0x04, 0, 0, 0, 0, 0, 0]),
            FaultKind::Controller,
        ),
        (
            CanFault::from_class(FaultClass::Transceiver),
            FaultKind::BusError,
        ),
    ];
    for (fault, kind) in by_kind {
        let before = core.faults().get(kind);
        core.on_event(&BusEvent::Fault(fault));
        assert_eq!(core.faults().get(kind), before + 1, "{kind}");
    }
    feed(&mut core, &chassis.set(0.01));
    assert_eq!(
        core.cycle(DT).state,
        DaemonState::Active,
        "only bus-off is failsafe"
    );
    core.on_event(&BusEvent::Fault(CanFault::from_class(FaultClass::BusOff)));
    // Even with a fresh set in the same cycle.
    feed(&mut core, &chassis.set(0.01));
    let out = core.cycle(DT);
    assert_eq!(out.state, DaemonState::Failsafe);
    assert_eq!(out.command, suspd::Command::ZERO_FORCE);
    let f = core.faults();
    assert_eq!(
        [
            f.get(FaultKind::NoAck),
            f.get(FaultKind::ErrorPassive),
            f.get(FaultKind::Controller),
            f.get(FaultKind::BusError),
            f.get(FaultKind::BusOff),
        ],
        [1, 1, 1, 1, 1]
    );
    assert_eq!(core.failsafe_entries(), 1);
}

/// The E2E counter a frame carries (the high nibble of byte 6 in our layout).
fn counter_of(frame: &CanFrame) -> u8 {
    frame.data()[6] >> 4
}

#[test]
fn frames_that_never_reached_the_bus_take_their_counters_back() {
    let config = CoreConfig {
        status_period_cycles: 1,
        ..CoreConfig::default()
    };
    let mut core = core(config);
    let first = core.cycle(DT);
    let status = first.status_frames.unwrap();
    // The next cycle's frames all fail to go out: the bus takes none of them.
    let lost = core.cycle(DT);
    core.commands_not_sent(lost.command_frames.len());
    core.status_not_sent(lost.status_frames.unwrap().len());
    let next = core.cycle(DT);
    for (sent, again) in first.command_frames.iter().zip(&next.command_frames) {
        assert_eq!(counter_of(again), (counter_of(sent) + 1) % 15, "{again:?}");
    }
    let next_status = next.status_frames.unwrap();
    for (sent, again) in status.iter().zip(&next_status) {
        assert_eq!(counter_of(again), (counter_of(sent) + 1) % 15, "{again:?}");
    }
    // The fault-counter frame that was not sent goes out next: the rotation is not skipped.
    let kind = |f: &CanFrame| match Message::from_frame(f).unwrap() {
        Message::SuspdFaultCounts(fc) => fc.fault_kind_raw(),
        other => panic!("{other:?}"),
    };
    assert_eq!(kind(&next_status[1]), kind(&status[1]) + 1);
    // Only the seat frame failed: the corner frame keeps its counter.
    let partly = core.cycle(DT);
    core.commands_not_sent(1);
    let after = core.cycle(DT);
    assert_eq!(
        counter_of(&after.command_frames[0]),
        (counter_of(&partly.command_frames[0]) + 1) % 15
    );
    assert_eq!(
        counter_of(&after.command_frames[1]),
        counter_of(&partly.command_frames[1])
    );
}

#[test]
fn silent_periods_before_a_cycle_count_towards_the_sensor_timeout() {
    let config = CoreConfig {
        sensor_timeout_cycles: 3,
        ..CoreConfig::default()
    };
    let mut core = core(config);
    let mut chassis = Chassis::new();
    feed(&mut core, &chassis.set(0.05));
    assert_eq!(core.cycle(DT).state, DaemonState::Active);
    // Frame-triggered: no set for three periods, then the cycle that sees it.
    core.note_silent_periods(3);
    let out = core.cycle(DT);
    assert_eq!(out.state, DaemonState::Failsafe);
    assert_eq!(out.command, suspd::Command::ZERO_FORCE);
    assert_eq!(core.faults().get(FaultKind::SensorTimeout), 3);
}
