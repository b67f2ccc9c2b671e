//! Arming a real-time run: before the road starts, the car is published at rest on the
//! real-time schedule until the controller's heartbeat has said ACTIVE, with no new failsafe
//! entry, for a steady run of heartbeats. A controller that is starting up, or a machine
//! whose first cycles are slow (cold caches, code run for the first time), then costs
//! waiting time instead of a failsafe in the middle of the road. Meanwhile `warm_up` runs each
//! cycle (the runtime steps a scratch car through it), so the step code's first run is not
//! on the clock either.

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

/// Publishes `node`'s resting state every `period` (the node is not stepped) and reads the
/// bus until the controller is steadily active; `log` sees every frame.
pub fn arm(
    bus: &mut dyn Transport,
    node: &mut PlantNode,
    period: Duration,
    timeout: Duration,
    log: &mut dyn FnMut(&canbus::CanFrame),
    warm_up: &mut dyn FnMut(),
) -> Result<Armed, ArmError> {
    let mut heartbeat_e2e = E2eReceiver::new(E2eConfig::default());
    let mut steady = 0u32;
    let mut failsafe_count = None;
    let start = Instant::now();
    let mut cycle = 0u32;
    loop {
        if start.elapsed() > timeout {
            return Err(ArmError::Timeout(timeout));
        }
        let set: Vec<canbus::CanFrame> = node.measurement_frames().collect();
        bus.send_together(&set)?;
        for f in &set {
            log(f);
        }
        warm_up();
        cycle += 1;
        let deadline = start + period * cycle;
        while let Some(r) = bus.recv_timeout(deadline.saturating_duration_since(Instant::now()))? {
            let Some(f) = r.frame() else { continue };
            log(f);
            let Ok(hb) = SuspdHeartbeat::from_frame(f) else {
                continue;
            };
            let spec = SuspdHeartbeat::SPEC;
            if heartbeat_e2e.check(spec, hb.bytes()).is_err()
                || spec.first_out_of_range(hb.bytes()).is_some()
            {
                steady = 0;
                continue;
            }
            let entries = hb.failsafe_entries_raw().max(0) as u64;
            let active = hb.suspd_state_value() == Some(SuspdState::Active);
            steady = if active && failsafe_count == Some(entries) {
                steady + 1
            } else {
                u32::from(active)
            };
            failsafe_count = Some(entries);
            if steady >= STEADY_HEARTBEATS {
                return Ok(Armed {
                    waited_s: start.elapsed().as_secs_f64(),
                    controller_failsafe_entries: entries,
                    controller_overruns: hb.overruns_raw().max(0) as u64,
                    next_set_at: Some(deadline),
                });
            }
        }
    }
}
