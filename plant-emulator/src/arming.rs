//! Arming a real-time run: before the road starts, the car stands at rest on a flat road,
//! published on the real-time schedule and answering the controller's commands, until the
//! controller's heartbeat has said ACTIVE, with no new failsafe entry, for a steady run of
//! heartbeats, and with SecOC the actuators have their freshness window (until then they
//! refuse every command, and a road started then begins with its watchdog tripping). A
//! controller that is starting up, or a machine whose first cycles are slow
//! (cold caches, code run for the first time), then costs waiting time instead of a failsafe
//! in the middle of the road, and the step code's first run is not on the road's clock. The
//! car must answer: a car held still against the commands, its sensors repeating one noisy
//! reading, was a car no observer could follow, and the road started from a wrong estimate.
//! The road then starts with the car as it stood.

use std::time::{Duration, Instant};

use canbus::Transport;
use suspension_dbc::e2e::{E2eConfig, E2eReceiver};
use suspension_dbc::{SuspdHeartbeat, SuspdState};

use crate::node::PlantNode;
use crate::road::Road;

/// Consecutive ACTIVE heartbeats, with an unchanged failsafe count, that arm the run.
pub const STEADY_HEARTBEATS: u32 = 5;

/// What arming saw.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Armed {
    /// Time from the first published set to the steady run, s.
    pub waited_s: f64,
    /// The controller's failsafe entries before the road (its heartbeat's count).
    pub controller_failsafe_entries: u64,
    /// The controller's loop overruns before the road (its heartbeat's count).
    pub controller_overruns: u64,
    /// When arming's next set was due: the road's first set goes out then, so the sets keep
    /// one phase from arming into the road (a controller locked to it stays locked).
    #[serde(skip)]
    pub next_set_at: Option<Instant>,
}

/// Why a run could not be armed.
#[derive(Debug, thiserror::Error)]
pub enum ArmError {
    /// No steady run of ACTIVE heartbeats within the timeout.
    #[error("no controller in control within {0:?} (no run of {STEADY_HEARTBEATS} ACTIVE heartbeats on the bus)")]
    Timeout(Duration),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] canbus::BusError),
}

/// A road without a bump, for scratch cars.
#[derive(Debug)]
pub struct Flat;

impl Road for Flat {
    fn heights(&self, _t: f64) -> [f64; 4] {
        [0.0; 4]
    }
}

/// Stands `node`'s car (see [`PlantNode::begin_standing`]) and publishes and steps it every
/// `period`, applying the commands that come, until the controller is steadily active; then
/// the road's car takes over from it. `log` sees every frame, `warm_up` the node after
/// each cycle (the runtime runs the road's CSV code on it).
pub fn arm(
    bus: &mut dyn Transport,
    node: &mut PlantNode,
    period: Duration,
    timeout: Duration,
    log: &mut dyn FnMut(&canbus::CanFrame),
    warm_up: &mut dyn FnMut(&PlantNode),
) -> Result<Armed, ArmError> {
    node.begin_standing();
    // The road's car takes over however arming ends.
    let armed = (|| -> Result<Armed, ArmError> {
        let mut heartbeats = Heartbeats::default();
        let start = Instant::now();
        let mut cycle = 0u32;
        loop {
            if start.elapsed() > timeout {
                return Err(ArmError::Timeout(timeout));
            }
            let mut set: Vec<canbus::CanFrame> = node.measurement_frames().collect();
            // The status frames as on the road: a controller whose speed first came with the
            // road's first set reworked its speed-dependent state, and logged it, then, and
            // in the VM overran the road's second cycle and tripped the watchdog.
            let status_cycle = node.is_status_cycle(u64::from(cycle));
            if status_cycle {
                set.push(node.status_frame(false));
                set.push(node.vehicle_speed_frame());
            }
            // SecOC: the actuators ask for their freshness window while the car stands.
            let nonce = || suspension_dbc::secoc::fresh_nonce().ok();
            set.extend(node.secoc_frames(status_cycle, nonce));
            bus.send_together(&set)?;
            for f in &set {
                log(f);
            }
            let step_at = start + period.mul_f64(f64::from(cycle) + 1.0 - COMPUTE_MARGIN);
            cycle += 1;
            let deadline = start + period * cycle;
            // As on the road: the commands that came by late in the cycle drive its plant steps.
            let mut armed = heartbeats.read_until(bus, node, step_at, log)?;
            node.advance();
            warm_up(node);
            if armed.is_none() {
                armed = heartbeats.read_until(bus, node, deadline, log)?;
            }
            if let Some(a) = armed {
                return Ok(Armed {
                    waited_s: start.elapsed().as_secs_f64(),
                    next_set_at: Some(deadline),
                    ..a
                });
            }
        }
    })();
    node.end_standing();
    armed
}

/// The share of a real-time cycle kept for the plant's own steps after its commands are read.
pub const COMPUTE_MARGIN: f64 = 0.1;

/// The controller's heartbeats so far.
#[derive(Debug)]
struct Heartbeats {
    e2e: E2eReceiver,
    steady: u32,
    failsafe_count: Option<u64>,
}

impl Default for Heartbeats {
    fn default() -> Self {
        Heartbeats {
            e2e: E2eReceiver::new(E2eConfig::default()),
            steady: 0,
            failsafe_count: None,
        }
    }
}

impl Heartbeats {
    /// Frames until `until`, commands applied to the node; the run is armed when a steady
    /// run of ACTIVE heartbeats is complete.
    fn read_until(
        &mut self,
        bus: &mut dyn Transport,
        node: &mut PlantNode,
        until: Instant,
        log: &mut dyn FnMut(&canbus::CanFrame),
    ) -> Result<Option<Armed>, ArmError> {
        while let Some(r) = bus.recv_timeout(until.saturating_duration_since(Instant::now()))? {
            let Some(f) = r.frame() else { continue };
            log(f);
            node.on_frame(f);
            let Ok(hb) = SuspdHeartbeat::from_frame(f) else {
                continue;
            };
            let spec = SuspdHeartbeat::SPEC;
            if self.e2e.check(spec, hb.bytes()).is_err()
                || spec.first_out_of_range(hb.bytes()).is_some()
            {
                self.steady = 0;
                continue;
            }
            let entries = hb.failsafe_entries_raw().max(0) as u64;
            let active =
                hb.suspd_state_value() == Some(SuspdState::Active) && node.takes_commands();
            self.steady = if active && self.failsafe_count == Some(entries) {
                self.steady + 1
            } else {
                u32::from(active)
            };
            self.failsafe_count = Some(entries);
            if self.steady >= STEADY_HEARTBEATS {
                return Ok(Some(Armed {
                    waited_s: 0.0,
                    controller_failsafe_entries: entries,
                    controller_overruns: hb.overruns_raw().max(0) as u64,
                    next_set_at: None,
                }));
            }
        }
        Ok(None)
    }
}
