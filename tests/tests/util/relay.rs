//! A node between suspd and the emulator, on any transport (two UDP ends, or a gateway
//! between two CAN FD interfaces): suspd's frames pass through a [`Down`] on their way to the
//! emulator; the emulator's pass back untouched.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use canbus::{CanFrame, Transport};

/// What a relay does with each of suspd's frames on its way to the emulator.
pub trait Down: Send + 'static {
    fn relay(&mut self, frame: &CanFrame) -> Vec<CanFrame>;
}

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
    fn relay(&mut self, frame: &CanFrame) -> Vec<CanFrame> {
        if self.attacker.is_none() && frame.is_fd() {
            let key: [u8; 16] = std::fs::read(&self.key_file).unwrap().try_into().unwrap();
            self.attacker = Some(hil::attack::Attacker::new(key, 7).all_at_once());
        }
        match self.attacker.as_mut() {
            Some(a) => a.relay(frame),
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
        let finished = Arc::new(AtomicBool::new(false));
        let mut suspd_tx = suspd_side.try_clone().unwrap();
        let mut emulator_tx = emulator_side.try_clone().unwrap();
        let wait = Duration::from_millis(20);
        let (stop_down, finished_down) = (Arc::clone(&stop), Arc::clone(&finished));
        let down = std::thread::spawn(move || {
            while !stop_down.load(Ordering::Relaxed) {
                let Some(r) = suspd_side.recv_timeout(wait).unwrap() else {
                    continue;
                };
                let Some(frame) = r.frame() else { continue };
                if finished_down.load(Ordering::Relaxed) {
                    continue;
                }
                emulator_tx.send_together(&down_with.relay(frame)).unwrap();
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
