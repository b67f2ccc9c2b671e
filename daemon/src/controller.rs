//! The daemon's control core, free of threads, clocks and sockets: frames in, one control
//! cycle at a time, frames out. The runtime drives it; tests drive it cycle by cycle.
//!
//! States: waiting for sensors → active → failsafe → shutdown. The first complete valid
//! STATE set makes it active. When no complete valid set has arrived for
//! `sensor_timeout_cycles` cycles it goes to failsafe (zero active force: the car rides on
//! its passive suspension) and returns to active only after `recovery_cycles` consecutive
//! cycles with a fresh valid set. Every rejected frame is counted by kind; the heartbeat and
//! the fault-counter frame (one kind per frame, in rotation) go out every status period.

use canbus::{CanFrame, CanId};
use suspension_dbc::e2e::{E2eConfig, E2eSender};
use suspension_dbc::{
    EmuRunState, EmuStatus, FaultKind as WireFaultKind, SuspdFaultCounts, SuspdHeartbeat,
    SuspdState,
};

use crate::frames::{CommandEncoder, FaultKind, StateAssembler, Verdict};
use crate::laws::{ControlLaw, LawName};
use crate::measurement::{Command, Measurement};

/// The daemon's state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DaemonState {
    /// No valid sensor set yet.
    WaitingForSensors,
    /// Running the control law.
    Active,
    /// Sensors stale or invalid: zero active force until a run of good cycles.
    Failsafe,
    /// Stopping: zero force sent, nothing more.
    Shutdown,
}

impl DaemonState {
    fn wire(self) -> SuspdState {
        match self {
            DaemonState::WaitingForSensors => SuspdState::WaitingForSensors,
            DaemonState::Active => SuspdState::Active,
            DaemonState::Failsafe => SuspdState::Failsafe,
            DaemonState::Shutdown => SuspdState::Shutdown,
        }
    }
}

/// Timing and fault handling of the core.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreConfig {
    /// Cycles without a complete valid set before failsafe.
    pub sensor_timeout_cycles: u32,
    /// Consecutive good cycles before leaving failsafe.
    pub recovery_cycles: u32,
    /// Cycles between heartbeats (and fault-counter frames).
    pub status_period_cycles: u32,
    /// Receivers' E2E settings.
    pub e2e: E2eConfig,
}

impl Default for CoreConfig {
    fn default() -> Self {
        CoreConfig {
            sensor_timeout_cycles: 3,
            recovery_cycles: 25,
            status_period_cycles: 10,
            e2e: E2eConfig::default(),
        }
    }
}

/// Counts of every fault kind since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultCounters {
    counts: [u64; 8],
}

impl FaultCounters {
    /// One more of this kind.
    pub fn add(&mut self, kind: FaultKind) {
        self.counts[kind.index()] += 1;
    }

    /// How many of this kind.
    pub fn get(&self, kind: FaultKind) -> u64 {
        self.counts[kind.index()]
    }
}

/// What one control cycle produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleOutput {
    /// The command sent.
    pub command: Command,
    /// Its two COMMAND frames.
    pub command_frames: [CanFrame; 2],
    /// Heartbeat and fault-counter frames, on status cycles.
    pub status_frames: Option<[CanFrame; 2]>,
    /// State after this cycle.
    pub state: DaemonState,
    /// Whether a fresh valid set was used this cycle.
    pub fresh: bool,
}

/// The control core.
#[derive(Debug)]
pub struct ControllerCore {
    config: CoreConfig,
    law: Box<dyn ControlLaw>,
    assembler: StateAssembler,
    encoder: CommandEncoder,
    state: DaemonState,
    latest: Option<Measurement>,
    fresh: bool,
    stale_cycles: u32,
    good_run: u32,
    faults: FaultCounters,
    faults_since_heartbeat: u16,
    overruns: u64,
    failsafe_entries: u64,
    cycle: u64,
    heartbeat_e2e: E2eSender,
    fault_e2e: E2eSender,
    fault_rotation: usize,
}

fn frame(id: u16, payload: [u8; 8]) -> CanFrame {
    CanFrame::from_payload(CanId::Standard(id), payload)
}

impl ControllerCore {
    /// A core running `law`.
    pub fn new(law: Box<dyn ControlLaw>, config: CoreConfig) -> Self {
        ControllerCore {
            config,
            law,
            assembler: StateAssembler::new(config.e2e),
            encoder: CommandEncoder::new(),
            state: DaemonState::WaitingForSensors,
            latest: None,
            fresh: false,
            stale_cycles: 0,
            good_run: 0,
            faults: FaultCounters::default(),
            faults_since_heartbeat: 0,
            overruns: 0,
            failsafe_entries: 0,
            cycle: 0,
            heartbeat_e2e: E2eSender::new(),
            fault_e2e: E2eSender::new(),
            fault_rotation: 0,
        }
    }

    /// The state.
    pub fn state(&self) -> DaemonState {
        self.state
    }

    /// The law.
    pub fn law(&self) -> &dyn ControlLaw {
        self.law.as_ref()
    }

    /// Swaps in a newly configured law (SIGHUP reload).
    pub fn replace_law(&mut self, law: Box<dyn ControlLaw>) {
        self.law = law;
    }

    /// Which law.
    pub fn law_name(&self) -> LawName {
        self.law.name()
    }

    /// Fault counts since start.
    pub fn faults(&self) -> &FaultCounters {
        &self.faults
    }

    /// Entries into failsafe since start.
    pub fn failsafe_entries(&self) -> u64 {
        self.failsafe_entries
    }

    /// Cycles run.
    pub fn cycles(&self) -> u64 {
        self.cycle
    }

    fn fault(&mut self, kind: FaultKind) {
        self.faults.add(kind);
        self.faults_since_heartbeat |= 1 << kind.index();
    }

    /// A received frame; returns what it did. Rejections are counted. An emulator reporting
    /// its road finished parks the core (waiting for sensors, not a fault).
    pub fn on_frame(&mut self, id: u16, data: &[u8]) -> Verdict {
        if id == EmuStatus::ID {
            if let Ok(status) = EmuStatus::decode(data) {
                if status.emu_run_state_value() == Some(EmuRunState::Finished) {
                    self.state = DaemonState::WaitingForSensors;
                    self.stale_cycles = 0;
                    self.latest = None;
                }
            }
        }
        let verdict = self.assembler.accept(id, data);
        match verdict {
            Verdict::Complete(m) => {
                self.latest = Some(m);
                self.fresh = true;
            }
            Verdict::Rejected(kind) => self.fault(kind),
            Verdict::Accepted | Verdict::Ignored => {}
        }
        verdict
    }

    /// Whether a complete valid set arrived since the last cycle.
    pub fn has_fresh_set(&self) -> bool {
        self.fresh
    }

    /// A cycle missed its deadline.
    pub fn note_overrun(&mut self) {
        self.overruns += 1;
        self.fault(FaultKind::Overrun);
    }

    fn advance_state(&mut self) {
        if self.fresh {
            self.stale_cycles = 0;
            self.good_run = self.good_run.saturating_add(1);
        } else {
            self.stale_cycles = self.stale_cycles.saturating_add(1);
            self.good_run = 0;
            if self.state != DaemonState::WaitingForSensors {
                self.fault(FaultKind::SensorTimeout);
            }
        }
        self.state = match self.state {
            DaemonState::WaitingForSensors if self.fresh => DaemonState::Active,
            DaemonState::Active if self.stale_cycles >= self.config.sensor_timeout_cycles => {
                self.failsafe_entries += 1;
                self.law.reset();
                DaemonState::Failsafe
            }
            DaemonState::Failsafe if self.good_run >= self.config.recovery_cycles => {
                DaemonState::Active
            }
            other => other,
        };
    }

    /// One control cycle, `dt` seconds after the last.
    pub fn cycle(&mut self, dt: f64) -> CycleOutput {
        let fresh = self.fresh;
        self.advance_state();
        let command = match (self.state, self.latest) {
            (DaemonState::Active, Some(m)) => self.law.step(&m, dt),
            _ => Command::ZERO_FORCE,
        };
        self.fresh = false;
        let command_frames = self.encoder.encode(&command);
        let status_frames = (self.cycle % u64::from(self.config.status_period_cycles.max(1)) == 0)
            .then(|| self.status_frames());
        self.cycle += 1;
        CycleOutput {
            command,
            command_frames,
            status_frames,
            state: self.state,
            fresh,
        }
    }

    /// The heartbeat and the next fault-counter frame.
    pub fn status_frames(&mut self) -> [CanFrame; 2] {
        let mut hb = SuspdHeartbeat::new();
        hb.set_suspd_state_value(self.state.wire());
        hb.set_control_law_value(self.law.name().wire_value());
        let saturate = |v: u64, max: f64| (v as f64).min(max);
        let _ = hb.set_active_faults(f64::from(self.faults_since_heartbeat));
        let _ = hb.set_overruns(saturate(self.overruns, 65535.0));
        let _ = hb.set_failsafe_entries(saturate(self.failsafe_entries, 4095.0));
        self.heartbeat_e2e
            .protect(SuspdHeartbeat::SPEC, hb.bytes_mut());
        self.faults_since_heartbeat = 0;
        let kind = WireFaultKind::ALL[self.fault_rotation % WireFaultKind::ALL.len()];
        self.fault_rotation += 1;
        let mut fc = SuspdFaultCounts::new();
        fc.set_fault_kind_value(kind);
        let count = saturate(self.faults.counts[kind.raw() as usize], 4_294_967_295.0);
        let spec = SuspdFaultCounts::SPEC;
        if let Some(signal) = spec
            .signals
            .iter()
            .find(|s| s.mux_value == Some(kind.raw() as u64))
        {
            let _ = signal.set(fc.bytes_mut(), spec, count);
        }
        self.fault_e2e.protect(spec, fc.bytes_mut());
        [
            frame(SuspdHeartbeat::ID, *hb.bytes()),
            frame(SuspdFaultCounts::ID, *fc.bytes()),
        ]
    }

    /// Stops: the zero-force command to send last.
    pub fn shutdown(&mut self) -> [CanFrame; 2] {
        self.state = DaemonState::Shutdown;
        self.encoder.encode(&Command::ZERO_FORCE)
    }
}
