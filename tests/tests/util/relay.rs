//! A node between suspd and the emulator, on any transport (two UDP ends, or a gateway
//! between two CAN FD interfaces): suspd's frames pass through a [`Down`] on their way to the
//! emulator; the emulator's pass back untouched.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use canbus::{CanFrame, Transport};

/// What a relay does with each of suspd's frames on its way to the emulator; `on_the_road`
/// once the emulator's status has reported [`FIRST_STEP`] of the road.
pub trait Down: Send + 'static {
    fn relay(&mut self, frame: &CanFrame, on_the_road: bool) -> Vec<CanFrame>;
}

/// The road's step from which the relay counts as on the road: the actuators have had their
/// first window for a while (a response to a request they had replaced by then is refused).
pub const FIRST_STEP: f64 = 100.0;

/// Every other command held back, every copy attack after each of the others. It reads the run's
/// key once the first authenticated frame comes (the key is made as the run starts).
pub struct Attacking {
    pub key_file: std::path::PathBuf,
    pub attacker: Option<hil::attack::Attacker>,
}

impl Attacking {
    pub fn new(key_file: std::path::PathBuf) -> Self {
        Self {
            key_file,
            attacker: None,
        }
    }
}

impl Down for Attacking {
    fn relay(&mut self, frame: &CanFrame, on_the_road: bool) -> Vec<CanFrame> {
        if self.attacker.is_none() && frame.is_fd() {
            let key: [u8; 16] = std::fs::read(&self.key_file).unwrap().try_into().unwrap();
            self.attacker = Some(hil::attack::Attacker::new(key, 7).all_at_once());
        }
        match self.attacker.as_mut() {
            Some(a) if on_the_road => a.relay(frame),
            Some(a) => {
                a.observe(frame);
                vec![*frame]
            }
            None => vec![*frame],
        }
    }
}

/// The relay's two threads. It passes nothing more of suspd's once the emulator's status
/// reports step `last_step` (some cycles before the road ends), so everything it sent
/// reached an emulator still reading.
pub struct Relay<D: Down> {
    stop: Arc<AtomicBool>,
    down: JoinHandle<D>,
    up: JoinHandle<()>,
}

impl<D: Down> Relay<D> {
    /// Starts relaying between `suspd_side` (where suspd is) and `emulator_side`.
    pub fn start(
        mut down_with: D,
        mut suspd_side: Box<dyn Transport>,
        mut emulator_side: Box<dyn Transport>,
        last_step: f64,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let on_the_road = Arc::new(AtomicBool::new(false));
        let finished = Arc::new(AtomicBool::new(false));
        let mut suspd_tx = suspd_side.try_clone().unwrap();
        let mut emulator_tx = emulator_side.try_clone().unwrap();
        let wait = Duration::from_millis(20);
        let (stop_down, finished_down) = (Arc::clone(&stop), Arc::clone(&finished));
        let road_down = Arc::clone(&on_the_road);
        let down = std::thread::spawn(move || {
            while !stop_down.load(Ordering::Relaxed) {
                let Some(r) = suspd_side.recv_timeout(wait).unwrap() else {
                    continue;
                };
                let Some(frame) = r.frame() else { continue };
                if finished_down.load(Ordering::Relaxed) {
                    continue;
                }
                let frames = down_with.relay(frame, road_down.load(Ordering::Relaxed));
                emulator_tx.send_together(&frames).unwrap();
            }
            down_with
        });
        let stop_up = Arc::clone(&stop);
        let up = std::thread::spawn(move || {
            while !stop_up.load(Ordering::Relaxed) {
                let Some(r) = emulator_side.recv_timeout(wait).unwrap() else {
                    continue;
                };
                let Some(frame) = r.frame() else { continue };
                if let Ok(status) = suspension_dbc::EmuStatus::from_frame(frame) {
                    let running =
                        status.emu_run_state_value() == Some(suspension_dbc::EmuRunState::Running);
                    if running && status.sim_step() >= FIRST_STEP {
                        on_the_road.store(true, Ordering::Relaxed);
                    }
                    if running && status.sim_step() >= last_step {
                        finished.store(true, Ordering::Relaxed);
                    }
                }
                suspd_tx.send(frame).unwrap();
            }
        });
        Self { stop, down, up }
    }

    /// Stops both threads; what the relay's [`Down`] holds.
    pub fn stop(self) -> D {
        self.stop.store(true, Ordering::Relaxed);
        self.up.join().unwrap();
        self.down.join().unwrap()
    }
}

/// The actuators' verdicts `got` against what `attacker` sent: every attack frame refused
/// with its kind, 10,000 and more of each, and every authentic command it passed on in order
/// accepted. Replays may count more: a sync response that answers a request the actuators
/// have replaced since (after a stall) is refused as one.
pub fn assert_every_attack_refused_by_kind(
    got: &std::collections::BTreeMap<String, u64>,
    attacker: &hil::attack::Attacker,
) {
    for (kind, sent) in attacker.expected_refusals() {
        if kind == "replay" {
            let late_responses = got[&kind] - sent.min(got[&kind]);
            assert!(
                got[&kind] >= sent && late_responses <= attacker.responses,
                "replay: {got:?}, {sent} sent, {} responses passed",
                attacker.responses
            );
        } else {
            assert_eq!(got[&kind], sent, "{kind}: {got:?}");
        }
    }
    // Each kind's refusals are its attack frames, to the frame (replays but for late
    // responses), so no attack frame was accepted and no authentic command during the
    // attack refused. Before it, the commands passed on untouched were accepted,
    // unsynchronised (before the actuators' first window) or sent before the emulator
    // listened.
    let before = attacker.passed;
    assert!(
        got["unsynchronised"] <= before,
        "{got:?}, {before} passed before"
    );
    assert!(
        (attacker.delivered_in_order()..=attacker.delivered_in_order() + before)
            .contains(&got["accepted"]),
        "{got:?}: {} delivered in order, {before} passed before the attack",
        attacker.delivered_in_order()
    );
    for attack in hil::attack::Attack::ALL {
        assert!(
            attacker.sent_of(attack) >= 10_000,
            "{attack:?}: {}",
            attacker.sent_of(attack)
        );
    }
}
