//! The sensor-fault scenario against a running suspd, on any bus: the test plays the chassis
//! (good STATE sets), injects one bad frame of each kind, falls silent, then resumes. The
//! bus-specific part is how a bad frame is put on the bus (a socket write, or `cansend`).

use std::collections::BTreeMap;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use canbus::Transport;
use hil::hil_run::sibling_binaries;
use suspension_dbc::e2e::protect;
use suspension_dbc::{Message, StateBodyPos, StateBodyVel, SuspdState};

/// Starts suspd on a bus and waits for its "ready" line.
pub fn start_suspd(bus: &str, law: &str) -> Child {
    let mut daemon = Command::new(sibling_binaries().unwrap().join("suspd"))
        .args(["--bus", bus, "--controller", law])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut ready = String::new();
    let stdout = daemon.stdout.take().unwrap();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut ready).unwrap();
    assert_eq!(ready.trim(), "ready");
    daemon
}

/// What the chassis side has heard from suspd: every heartbeat state in order and the latest
/// count of each fault kind.
#[derive(Default)]
struct Heard {
    states: Vec<SuspdState>,
    counts: BTreeMap<i64, f64>,
}

impl Heard {
    /// Reads the bus for `span`.
    fn listen(&mut self, bus: &mut dyn Transport, span: Duration) {
        let until = Instant::now() + span;
        while Instant::now() < until {
            let Some(r) = bus
                .recv_timeout(until.saturating_duration_since(Instant::now()))
                .unwrap()
            else {
                continue;
            };
            let Some(f) = r.frame() else { continue };
            match Message::decode(f.id().raw() as u16, f.data()) {
                Ok(Message::SuspdHeartbeat(hb)) => {
                    self.states.push(hb.suspd_state_value().unwrap())
                }
                Ok(Message::SuspdFaultCounts(fc)) => {
                    let kind = fc.fault_kind_raw();
                    let counter = suspension_dbc::SuspdFaultCounts::SPEC
                        .signals
                        .iter()
                        .find(|s| s.mux_value == Some(kind as u64));
                    if let Some(s) = counter {
                        self.counts.insert(kind, s.value(fc.bytes()));
                    }
                }
                _ => {}
            }
        }
    }
}

/// Good sets every half millisecond for `ms`, so every 2 ms control cycle sees a fresh one;
/// returns the last set sent.
fn send_sets(
    chassis: &mut dyn Transport,
    encoder: &mut plant_emulator::frames::StateEncoder,
    ms: u64,
    heard: &mut Heard,
) -> Vec<canbus::CanFrame> {
    let at_rest = [0.0; 16];
    let mut last = Vec::new();
    for _ in 0..2 * ms {
        last = encoder.encode(&at_rest).to_vec();
        for f in &last {
            chassis.send(f).unwrap();
        }
        heard.listen(chassis, Duration::from_micros(500));
    }
    last
}

/// Puts one raw frame (standard id, payload) on the bus, by the chassis' socket or otherwise.
pub type Injector<'a> = &'a mut dyn FnMut(&mut dyn Transport, u16, &[u8]);

/// Runs the scenario against a suspd already listening on the chassis' bus.
pub fn run(chassis: &mut dyn Transport, inject: Injector) {
    let mut encoder = plant_emulator::frames::StateEncoder::new();
    let mut heard = Heard::default();
    let mut last = send_sets(chassis, &mut encoder, 100, &mut heard);
    let waited = Instant::now();
    while heard.states.last() != Some(&SuspdState::Active) {
        assert!(
            waited.elapsed() < Duration::from_secs(5),
            "never active: {:?}",
            heard.states
        );
        last = send_sets(chassis, &mut encoder, 20, &mut heard);
    }

    // One frame of each fault kind.
    let body_pos = &last[0];
    let mut bad_crc = body_pos.data().to_vec();
    bad_crc[0] ^= 0x01;
    inject(chassis, StateBodyPos::ID, &bad_crc); // BAD_CRC
    inject(chassis, StateBodyPos::ID, &body_pos.data()[..6]); // BAD_LENGTH
    inject(chassis, StateBodyPos::ID, body_pos.data()); // COUNTER_REPEAT
    let counter = (body_pos.data()[6] >> 4) % 15;
    let mut jumped = [0u8; 8];
    protect(StateBodyPos::SPEC, &mut jumped, (counter + 6) % 15);
    inject(chassis, StateBodyPos::ID, &jumped); // COUNTER_JUMP
    let vel_counter = (last[1].data()[6] >> 4) % 15;
    let mut out_of_range = StateBodyVel::new();
    StateBodyVel::SPEC
        .signal("BODY_HEAVE_RATE")
        .unwrap()
        .set_raw_unchecked(out_of_range.bytes_mut(), 4090);
    protect(
        StateBodyVel::SPEC,
        out_of_range.bytes_mut(),
        (vel_counter + 1) % 15,
    );
    inject(chassis, StateBodyVel::ID, out_of_range.bytes()); // OUT_OF_RANGE
    inject(chassis, 0x7AB, &[0; 8]); // UNKNOWN_ID

    // Silence: no valid set for many cycles. The heartbeat says failsafe.
    heard.states.clear();
    heard.listen(chassis, Duration::from_millis(300));
    assert_eq!(
        heard.states.last(),
        Some(&SuspdState::Failsafe),
        "{:?}",
        heard.states
    );
    for (kind, name) in [
        (0, "BAD_CRC"),
        (1, "BAD_LENGTH"),
        (2, "COUNTER_REPEAT"),
        (3, "COUNTER_JUMP"),
        (4, "OUT_OF_RANGE"),
        (6, "UNKNOWN_ID"),
    ] {
        let n = heard.counts.get(&kind).copied().unwrap_or(0.0);
        eprintln!("{name}: {n}");
        assert!(n >= 1.0, "{name} counted: {:?}", heard.counts);
    }
    assert_eq!(heard.counts.get(&0), Some(&1.0), "one bad CRC");
    assert_eq!(heard.counts.get(&1), Some(&1.0), "one bad length");
    assert!(
        heard.counts.get(&5).copied().unwrap_or(0.0) >= 3.0,
        "sensor timeouts counted: {:?}",
        heard.counts
    );

    // Good sets again (the stream's counters resynchronise first): failsafe holds for the
    // recovery run of 25 cycles (50 ms), then active.
    heard.states.clear();
    let resumed = Instant::now();
    let mut active_after = None;
    while resumed.elapsed() < Duration::from_secs(5) && active_after.is_none() {
        send_sets(chassis, &mut encoder, 5, &mut heard);
        if heard.states.last() == Some(&SuspdState::Active) {
            active_after = Some(resumed.elapsed());
        }
    }
    let active_after = active_after.expect("back to active");
    let failsafe_beats = heard
        .states
        .iter()
        .take_while(|s| **s == SuspdState::Failsafe)
        .count();
    eprintln!(
        "after resuming: {failsafe_beats} failsafe heartbeats, then {:?}; active after {active_after:?}",
        heard.states.get(failsafe_beats)
    );
    assert_eq!(heard.states.first(), Some(&SuspdState::Failsafe));
    assert!(
        active_after >= Duration::from_millis(50),
        "active again after {active_after:?}, before the 25-cycle run"
    );
}
