//! The sensor-fault scenario against a running suspd, on any bus: the test plays the chassis
//! (good STATE sets), injects one bad frame of each kind, falls silent, then resumes. The
//! bus-specific part is how a bad frame is put on the bus (a socket write, or `cansend`).

use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use canbus::Transport;
use hil::child::Reaped;
use hil::hil_run::sibling_binaries;
use suspension_dbc::e2e::protect;
use suspension_dbc::{Message, StateBodyPos, StateBodyVel, SuspdState};

/// Starts suspd on a bus and waits for its "ready" line.
pub fn start_suspd(bus: &str, law: &str) -> Reaped {
    start_suspd_logging_to(bus, law, Stdio::null())
}

/// The same, with suspd's log (stderr) going to `log`.
pub fn start_suspd_logging_to(bus: &str, law: &str, log: Stdio) -> Reaped {
    start_suspd_with(bus, law, &[], log)
}

/// suspd with more arguments (real-time options, say), its log going to `log`.
pub fn start_suspd_with(bus: &str, law: &str, extra: &[String], log: Stdio) -> Reaped {
    // These chassis play the STATE group unless told otherwise.
    let group: &[&str] = if extra.iter().any(|a| a == "--measurements") {
        &[]
    } else {
        &["--measurements", "state"]
    };
    let mut daemon = Reaped::new(
        Command::new(sibling_binaries().unwrap().join("suspd"))
            .args(["--bus", bus, "--controller", law])
            .args(group)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .unwrap(),
    );
    let mut ready = String::new();
    let stdout = daemon.stdout.take().unwrap();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut ready).unwrap();
    assert_eq!(ready.trim(), "ready");
    daemon
}

/// What the chassis side has heard from suspd: every heartbeat state in order, the latest
/// count of each fault kind, and the largest corner command.
#[derive(Default)]
pub struct Heard {
    /// Heartbeat states, in order.
    pub states: Vec<SuspdState>,
    /// FAULT_KIND value to its latest count.
    pub counts: BTreeMap<i64, f64>,
    /// Largest |corner force| commanded, N.
    pub peak_force: f64,
    /// Every heartbeat: state, failsafe entries so far, the fault kinds seen in its period.
    pub beats: Vec<Beat>,
    /// SUSP_CMD_CORNERS frames heard.
    pub commands: usize,
    /// The E2E counter of the last corner command heard.
    pub last_command_counter: Option<u8>,
    /// Each corner command's counter step from the one heard before it (1 without a gap).
    pub command_counter_steps: Vec<u8>,
}

/// One heartbeat.
#[derive(Debug, Clone, Copy)]
pub struct Beat {
    /// SUSPD_STATE.
    pub state: SuspdState,
    /// FAILSAFE_ENTRIES.
    pub failsafe_entries: i64,
    /// ACTIVE_FAULTS: bit n is FAULT_KIND n.
    pub faults: i64,
    /// Corner commands heard before it.
    pub after_commands: usize,
    /// When it was heard.
    pub at: Instant,
}

impl Beat {
    /// Whether this heartbeat's period saw a fault of this kind.
    pub fn saw(&self, kind: suspension_dbc::FaultKind) -> bool {
        self.faults >> kind.raw() & 1 == 1
    }
}

impl Heard {
    /// The latest count of a fault kind, 0 if never heard.
    pub fn count(&self, kind: suspension_dbc::FaultKind) -> f64 {
        self.counts.get(&kind.raw()).copied().unwrap_or(0.0)
    }

    /// Reads the bus for `span`.
    pub fn listen(&mut self, bus: &mut dyn Transport, span: Duration) {
        let until = Instant::now() + span;
        while Instant::now() < until {
            let Some(r) = bus
                .recv_timeout(until.saturating_duration_since(Instant::now()))
                .unwrap()
            else {
                continue;
            };
            let Some(f) = r.frame() else { continue };
            match Message::from_frame(f) {
                Ok(Message::SuspdHeartbeat(hb)) => {
                    let state = hb.suspd_state_value().unwrap();
                    self.states.push(state);
                    self.beats.push(Beat {
                        state,
                        failsafe_entries: hb.failsafe_entries_raw(),
                        faults: hb.active_faults_raw(),
                        after_commands: self.commands,
                        at: Instant::now(),
                    });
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
                Ok(Message::SuspCmdCorners(c)) => {
                    self.commands += 1;
                    let counter = f.data()[6] >> 4;
                    if let Some(last) = self.last_command_counter {
                        self.command_counter_steps.push((counter + 15 - last) % 15);
                    }
                    self.last_command_counter = Some(counter);
                    for f in [
                        c.cmd_force_fl(),
                        c.cmd_force_fr(),
                        c.cmd_force_rl(),
                        c.cmd_force_rr(),
                    ]
                    .into_iter()
                    .flatten()
                    {
                        self.peak_force = self.peak_force.max(f.abs());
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

/// The chassis side of a test: publishes good STATE sets and keeps what suspd says.
pub struct Chassis<'a> {
    bus: &'a mut dyn Transport,
    encoder: plant_emulator::frames::StateEncoder,
    heard: Heard,
    last: Vec<canbus::CanFrame>,
}

impl<'a> Chassis<'a> {
    /// Sends good sets until suspd's heartbeat says ACTIVE.
    pub fn until_active(bus: &'a mut dyn Transport) -> Self {
        let mut chassis = Chassis {
            bus,
            encoder: plant_emulator::frames::StateEncoder::new(),
            heard: Heard::default(),
            last: Vec::new(),
        };
        chassis.send_sets(100);
        let waited = Instant::now();
        while chassis.heard.states.last() != Some(&SuspdState::Active) {
            assert!(
                waited.elapsed() < Duration::from_secs(5),
                "never active: {:?}",
                chassis.heard.states
            );
            chassis.send_sets(20);
        }
        chassis
    }

    fn send_sets(&mut self, ms: u64) {
        self.last = send_sets(self.bus, &mut self.encoder, ms, &mut self.heard);
    }

    /// One frame of each kind suspd must reject, built from the last good set.
    pub fn inject_one_of_each_fault(&mut self, inject: Injector) {
        let body_pos = self.last[0];
        let mut bad_crc = body_pos.data().to_vec();
        bad_crc[0] ^= 0x01;
        inject(self.bus, StateBodyPos::ID, &bad_crc); // BAD_CRC
        inject(self.bus, StateBodyPos::ID, &body_pos.data()[..6]); // BAD_LENGTH
        inject(self.bus, StateBodyPos::ID, body_pos.data()); // COUNTER_REPEAT
        let counter = (body_pos.data()[6] >> 4) % 15;
        let mut jumped = [0u8; 8];
        protect(StateBodyPos::SPEC, &mut jumped, (counter + 6) % 15);
        inject(self.bus, StateBodyPos::ID, &jumped); // COUNTER_JUMP
        let vel_counter = (self.last[1].data()[6] >> 4) % 15;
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
        inject(self.bus, StateBodyVel::ID, out_of_range.bytes()); // OUT_OF_RANGE
        inject(self.bus, 0x7AB, &[0; 8]); // UNKNOWN_ID
    }

    /// Sends nothing for `span`; returns the heartbeat states heard meanwhile.
    pub fn fall_silent(&mut self, span: Duration) -> Vec<SuspdState> {
        self.heard.states.clear();
        self.heard.beats.clear();
        self.heard.commands = 0;
        self.heard.listen(self.bus, span);
        self.heard.states.clone()
    }

    /// The latest count of a fault kind (the DBC's FAULT_KIND value), 0 if never heard.
    pub fn count(&self, kind: i64) -> f64 {
        self.heard.counts.get(&kind).copied().unwrap_or(0.0)
    }

    /// Sends good sets again until the heartbeat says ACTIVE: the time that took and the
    /// number of FAILSAFE heartbeats heard before it.
    pub fn resume_until_active(&mut self) -> (Duration, usize) {
        self.heard.states.clear();
        let resumed = Instant::now();
        while resumed.elapsed() < Duration::from_secs(10) {
            self.send_sets(5);
            if self.heard.states.last() == Some(&SuspdState::Active) {
                let failsafe_beats = self
                    .heard
                    .states
                    .iter()
                    .take_while(|s| **s == SuspdState::Failsafe)
                    .count();
                return (resumed.elapsed(), failsafe_beats);
            }
        }
        panic!("not active again within 10 s: {:?}", self.heard.states);
    }
}

/// Every rejected frame is counted by its kind in SUSPD_FAULT_COUNTS.
pub fn rejected_frames_are_counted_by_kind(bus: &mut dyn Transport, inject: Injector) {
    let mut chassis = Chassis::until_active(bus);
    chassis.inject_one_of_each_fault(inject);
    // The counter frame goes round its thirteen kinds every 260 ms.
    chassis.fall_silent(Duration::from_millis(400));
    for (kind, name) in [
        (0, "BAD_CRC"),
        (1, "BAD_LENGTH"),
        (2, "COUNTER_REPEAT"),
        (3, "COUNTER_JUMP"),
        (4, "OUT_OF_RANGE"),
        (6, "UNKNOWN_ID"),
    ] {
        eprintln!("{name}: {}", chassis.count(kind));
        assert!(chassis.count(kind) >= 1.0, "{name} not counted");
    }
    assert_eq!(chassis.count(0), 1.0, "one bad CRC");
    assert_eq!(chassis.count(1), 1.0, "one bad length");
}

/// No valid set for 3 cycles: failsafe, and the sensor timeouts are counted.
pub fn silence_means_failsafe(bus: &mut dyn Transport) {
    let mut chassis = Chassis::until_active(bus);
    let states = chassis.fall_silent(Duration::from_millis(300));
    assert_eq!(states.last(), Some(&SuspdState::Failsafe), "{states:?}");
    assert!(
        chassis.count(5) >= 3.0,
        "sensor timeouts counted: {}",
        chassis.count(5)
    );
}

/// Frame-triggered (a cycle per set), the sets stop: suspd cycles on its own clock, a
/// FAILSAFE heartbeat within the three cycles of the timeout and one status period (ten
/// cycles) of the last set, and a command every period meanwhile.
pub fn frame_triggered_silence_means_failsafe_on_suspds_own_clock(bus: &mut dyn Transport) {
    let mut chassis = Chassis::until_active(bus);
    let silent_from = Instant::now();
    let span = Duration::from_millis(400);
    chassis.fall_silent(span);
    let heard = &chassis.heard;
    let first_failsafe = heard
        .beats
        .iter()
        .find(|b| b.state == SuspdState::Failsafe)
        .unwrap_or_else(|| {
            panic!(
                "no FAILSAFE heartbeat in {span:?} of silence: {:?}",
                heard.states
            )
        });
    let after = first_failsafe.at - silent_from;
    eprintln!(
        "silence: FAILSAFE after {} commands and {after:?}; {} commands in {span:?}",
        first_failsafe.after_commands, heard.commands
    );
    // A command already on its way when the sets stopped is one more.
    assert!(
        first_failsafe.after_commands <= 3 + 10 + 1,
        "FAILSAFE only after {} cycles of silence",
        first_failsafe.after_commands
    );
    assert!(
        after < Duration::from_millis(100),
        "FAILSAFE after {after:?}"
    );
    // 200 periods at 500 Hz; half of them leaves room for a loaded machine.
    assert!(
        heard.commands >= 100,
        "{} commands in {span:?} of silence: suspd stopped cycling",
        heard.commands
    );
    assert_eq!(
        heard.states.last(),
        Some(&SuspdState::Failsafe),
        "{:?}",
        heard.states
    );
}

/// The link goes down (or the interface away) for `span` (`set_link(false)`) and comes back
/// (`set_link(true)`), the chassis silent meanwhile: suspd is ACTIVE again after its recovery run, and every corner
/// command heard carries the counter after the one before it (none was counted for a frame
/// the bus refused). Returns the heartbeat states heard after the link came back.
pub fn link_down_and_up(
    bus: &mut dyn Transport,
    set_link: &mut dyn FnMut(bool, &mut dyn Transport),
    span: Duration,
    lost_in_flight: bool,
) -> Vec<SuspdState> {
    let mut chassis = Chassis::until_active(bus);
    chassis.fall_silent(Duration::from_millis(50));
    let heard_before_outage = chassis.heard.command_counter_steps.len();
    set_link(false, &mut *chassis.bus);
    std::thread::sleep(span);
    // `set_link(true)` gets the chassis's bus: an interface created again needs binding
    // again before it is up, or the chassis misses suspd's first commands on it.
    set_link(true, &mut *chassis.bus);
    // The socket reports the link's going down (or the interface's going away) once, on
    // its next read.
    let _ = chassis.bus.recv_timeout(Duration::ZERO);
    let (after, _) = chassis.resume_until_active();
    eprintln!("link back: active again after {after:?}");
    chassis.fall_silent(Duration::from_millis(50));
    let steps = &chassis.heard.command_counter_steps;
    assert!(
        steps.len() > 20,
        "{} corner commands heard",
        steps.len() + 1
    );
    // A frame the kernel took just as the interface was deleted is lost with it: at most
    // one step of 2 then (`lost_in_flight`), which the actuators' E2E accepts (max delta 2).
    let gaps: Vec<&u8> = steps.iter().filter(|s| **s != 1).collect();
    let allowed = match lost_in_flight {
        true => gaps.len() <= 1 && gaps.iter().all(|s| **s == 2),
        false => gaps.is_empty(),
    };
    // Where each was, counted in commands from the first one heard after the outage.
    let at: Vec<(i64, u8)> = steps
        .iter()
        .enumerate()
        .filter(|(_, s)| **s != 1)
        .map(|(k, s)| (k as i64 - heard_before_outage as i64, *s))
        .collect();
    assert!(
        allowed,
        "corner command counter steps other than 1: {gaps:?} (at, step: {at:?}; {} commands heard in all)",
        steps.len() + 1
    );
    chassis.heard.states.clone()
}

/// After failsafe, good sets bring suspd back to active only after the recovery run of 25
/// good cycles (50 ms at 500 Hz).
pub fn active_again_only_after_a_run_of_good_cycles(bus: &mut dyn Transport) {
    let mut chassis = Chassis::until_active(bus);
    let states = chassis.fall_silent(Duration::from_millis(200));
    assert_eq!(states.last(), Some(&SuspdState::Failsafe), "{states:?}");
    let (after, failsafe_beats) = chassis.resume_until_active();
    eprintln!("after resuming: {failsafe_beats} failsafe heartbeats, active after {after:?}");
    assert!(failsafe_beats >= 1, "failsafe held at first");
    assert!(
        after >= Duration::from_millis(50),
        "active again after {after:?}, before the 25-cycle run"
    );
}
