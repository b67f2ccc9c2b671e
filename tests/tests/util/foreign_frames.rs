//! Frames that are not ours against a running suspd, on any bus: 29-bit frames whose low bits
//! are a STATE or status id and which carry valid payloads, and remote frames on those ids,
//! are counted as unknown and never decoded; CAN error frames are counted by class and a
//! bus-off one means failsafe.

use std::time::{Duration, Instant};

use canbus::{CanFault, CanFrame, CanId, FaultClass, Transport};
use plant_emulator::frames::StateEncoder;
use suspension_dbc::e2e::E2eSender;
use suspension_dbc::{
    EmuRunState, EmuStatus, FaultKind, SuspdFaultCounts, SuspdHeartbeat, SuspdState,
};

use crate::sensor_faults::{Beat, Heard};

/// The car at rest, and heaved 0.3 m with everything else still: what an alias carries.
const AT_REST: [f64; 16] = [0.0; 16];
const HEAVED: [f64; 16] = {
    let mut x = [0.0; 16];
    x[5] = 0.3;
    x
};

/// Every way a frame can carry our id's bits without being ours.
fn aliases(genuine: &CanFrame) -> [CanFrame; 4] {
    let low = genuine.id().raw();
    let data: [u8; 8] = genuine.data().try_into().unwrap_or([0; 8]);
    [
        CanFrame::from_payload(CanId::Extended(low), data),
        CanFrame::from_payload(CanId::Extended(0x1800_0000 | low), data),
        CanFrame::remote(genuine.id(), 8).unwrap(),
        CanFrame::remote(genuine.id(), 0).unwrap(),
    ]
}

/// Valid (E2E-protected, in range) status payloads: a FINISHED emulator status, a
/// heartbeat and a fault-counter frame.
fn status_frames(senders: &mut [E2eSender; 3]) -> [CanFrame; 3] {
    let mut emu = EmuStatus::new();
    emu.set_emu_run_state_value(EmuRunState::Finished);
    senders[0].protect(EmuStatus::SPEC, emu.bytes_mut());
    let mut hb = SuspdHeartbeat::new();
    hb.set_suspd_state_value(SuspdState::Active);
    senders[1].protect(SuspdHeartbeat::SPEC, hb.bytes_mut());
    let mut fc = SuspdFaultCounts::new();
    fc.set_fault_count_bad_crc_saturating(1.0);
    senders[2].protect(SuspdFaultCounts::SPEC, fc.bytes_mut());
    [emu.to_frame(), hb.to_frame(), fc.to_frame()]
}

/// A fresh suspd (waiting for sensors) sees only aliases of every STATE and status frame:
/// it stays waiting and counts each as unknown.
pub fn aliases_alone_are_unknown_and_never_make_suspd_active(bus: &mut dyn Transport) {
    let mut heard = Heard::default();
    let mut heaved = StateEncoder::new();
    let mut status = Default::default();
    let mut sent = 0u32;
    for _ in 0..25 {
        let state = heaved.encode(&HEAVED);
        for genuine in state.iter().chain(status_frames(&mut status).iter()) {
            for alias in aliases(genuine) {
                bus.send(&alias).unwrap();
                sent += 1;
            }
        }
        bus.flush().unwrap();
        heard.listen(bus, Duration::from_millis(2));
    }
    // The fault-counter frame goes round its thirteen kinds every 260 ms.
    heard.listen(bus, Duration::from_millis(400));
    eprintln!(
        "{sent} aliases sent; UNKNOWN_ID {}; states {:?}",
        heard.count(FaultKind::UnknownId),
        heard.states
    );
    assert!(!heard.states.is_empty(), "heartbeats heard");
    assert!(
        heard
            .states
            .iter()
            .all(|s| *s == SuspdState::WaitingForSensors),
        "{:?}",
        heard.states
    );
    assert_eq!(heard.count(FaultKind::UnknownId), f64::from(sent));
    assert_eq!(heard.peak_force, 0.0);
}

/// Genuine sets of the car at rest, each preceded by aliases carrying a heaved car's frames
/// with the same counters: suspd goes active on the genuine sets, commands what they say
/// (no force at rest, for LQR), and no genuine frame is refused as a repeated counter.
pub fn aliases_never_displace_genuine_frames(bus: &mut dyn Transport) {
    let mut heard = Heard::default();
    let mut genuine = StateEncoder::new();
    let mut heaved = StateEncoder::new();
    let mut sent = 0u32;
    let started = Instant::now();
    let mut last = Instant::now();
    let mut longest_gap = Duration::ZERO;
    while started.elapsed() < Duration::from_millis(600) {
        longest_gap = longest_gap.max(last.elapsed());
        last = Instant::now();
        let fake = heaved.encode(&HEAVED);
        for frame in &fake {
            for alias in aliases(frame) {
                bus.send(&alias).unwrap();
                sent += 1;
            }
        }
        for frame in genuine.encode(&AT_REST) {
            bus.send(&frame).unwrap();
        }
        bus.flush().unwrap();
        heard.listen(bus, Duration::from_micros(1000));
    }
    let while_sent = heard.states.clone();
    eprintln!("longest gap between sets sent: {longest_gap:?}");
    // Silence now (so failsafe later); the fault counters finish their round.
    heard.listen(bus, Duration::from_millis(400));
    eprintln!(
        "{sent} aliases beside genuine sets; UNKNOWN_ID {}, COUNTER_REPEAT {}, peak force {} N; states {:?}",
        heard.count(FaultKind::UnknownId),
        heard.count(FaultKind::CounterRepeat),
        heard.peak_force,
        heard.states
    );
    // Active on the genuine sets. (A failsafe may still come from a stall of this sender on
    // a busy machine; what aliases must never do is displace or corrupt a set, below.)
    assert!(while_sent.contains(&SuspdState::Active), "{while_sent:?}");
    assert_eq!(heard.count(FaultKind::UnknownId), f64::from(sent));
    assert_eq!(heard.count(FaultKind::CounterRepeat), 0.0);
    assert_eq!(heard.count(FaultKind::BadCrc), 0.0);
    assert!(
        heard.peak_force < 1.0,
        "commanded {} N: an alias's 0.3 m heave was used",
        heard.peak_force
    );
}

/// Failsafe entries in `beats` that no sensor timeout explains: a heartbeat whose count of
/// entries rose while its period saw no SENSOR_TIMEOUT.
fn unexplained_failsafe_entries(beats: &[Beat], cause: FaultKind) -> Vec<Beat> {
    beats
        .windows(2)
        .filter(|w| w[1].failsafe_entries > w[0].failsafe_entries)
        .map(|w| w[1])
        .filter(|b| !b.saw(FaultKind::SensorTimeout) && !b.saw(cause))
        .collect()
}

/// Error frames while active: each counted by its class; none but bus-off sends suspd to
/// failsafe, and bus-off does at once. (On a slow machine sets can come late enough for a
/// sensor-timeout failsafe too; those are told apart by the heartbeat's fault bits.)
pub fn error_frames_are_counted_by_class_and_bus_off_means_failsafe(bus: &mut dyn Transport) {
    let mut heard = Heard::default();
    let mut chassis = StateEncoder::new();
    let mut sets = |bus: &mut dyn Transport, heard: &mut Heard, ms: u64| {
        for _ in 0..2 * ms {
            for frame in chassis.encode(&AT_REST) {
                bus.send(&frame).unwrap();
            }
            bus.flush().unwrap();
            heard.listen(bus, Duration::from_micros(500));
        }
    };
    let waited = Instant::now();
    while heard.states.last() != Some(&SuspdState::Active) {
        assert!(waited.elapsed() < Duration::from_secs(30), "never active");
        sets(bus, &mut heard, 50);
    }
    let passive = CanFault::new(0x004, [0, 0x10, 0, 0, 0, 0, 0, 0]);
    let warning = CanFault::new(0x004, [0, 0x04, 0, 0, 0, 0, 0, 0]);
    for fault in [
        CanFault::from_class(FaultClass::NoAck),
        passive,
        warning,
        CanFault::from_class(FaultClass::Protocol),
    ] {
        bus.send_fault(&fault).unwrap();
    }
    heard.beats.clear();
    sets(bus, &mut heard, 400);
    let no_bus_off = unexplained_failsafe_entries(&heard.beats, FaultKind::BusOff);
    assert!(
        no_bus_off.is_empty(),
        "failsafe without bus-off: {no_bus_off:?}"
    );
    for kind in [
        FaultKind::NoAck,
        FaultKind::ErrorPassive,
        FaultKind::Controller,
        FaultKind::BusError,
    ] {
        assert_eq!(heard.count(kind), 1.0, "{kind}");
    }
    assert_eq!(heard.count(FaultKind::BusOff), 0.0);

    let before = *heard.beats.last().expect("heartbeats heard");
    bus.send_fault(&CanFault::from_class(FaultClass::BusOff))
        .unwrap();
    heard.beats.clear();
    sets(bus, &mut heard, 400);
    eprintln!("after bus-off: {:?}", heard.beats);
    assert_eq!(heard.count(FaultKind::BusOff), 1.0);
    // The heartbeat whose period had the bus-off says FAILSAFE, with one more entry unless
    // a sensor timeout had it in failsafe already.
    let with_bus_off = heard
        .beats
        .iter()
        .find(|b| b.saw(FaultKind::BusOff))
        .expect("a heartbeat reports the bus-off");
    assert_eq!(with_bus_off.state, SuspdState::Failsafe, "{with_bus_off:?}");
    assert!(
        with_bus_off.failsafe_entries > before.failsafe_entries
            || before.state == SuspdState::Failsafe,
        "{before:?} then {with_bus_off:?}"
    );
    assert!(
        heard
            .beats
            .iter()
            .skip_while(|b| !b.saw(FaultKind::BusOff))
            .any(|b| b.state == SuspdState::Active),
        "back in control after the recovery run: {:?}",
        heard.beats
    );
}
