//! The daemon's control core, free of threads, clocks and sockets: frames in, one control
//! cycle at a time, frames out. The runtime drives it; tests drive it cycle by cycle.
//!
//! States: waiting for sensors → active → failsafe → shutdown. The first complete valid
//! STATE set makes it active. When no complete valid set has arrived for
//! `sensor_timeout_cycles` cycles, or a CAN error frame reports bus-off, it goes to failsafe
//! (zero active force: the car rides on its passive suspension) and returns to active only
//! after `recovery_cycles` consecutive cycles with a fresh valid set. Every rejected frame is counted by kind; the heartbeat and
//! the fault-counter frame (one kind per frame, in rotation) go out every status period.

use canbus::{BusEvent, CanFault, CanFrame};
use suspension_dbc::e2e::{E2eConfig, E2eReceiver, E2eSender};
use suspension_dbc::{
    EmuRunState, EmuStatus, Message, SecocSyncRequest, SuspdFaultCounts, SuspdHeartbeat,
    VehicleSpeed,
};

use crate::bus_faults::fault_kinds;
use crate::estimate_log::{EstimateRow, EstimateSink};
use crate::frames::SensorSet;
use crate::frames::{
    check_payload, decode_fault, CommandEncoder, CommandFrames, FaultKind, SensorAssembler,
    StateAssembler, Verdict,
};
use crate::laws::{ControlLaw, LawName};
use crate::measurement::{Command, Measurement};
use crate::observer::innovation::Change;
use crate::observer::{EstimateStatus, Observer};
use crate::relative_state::RelativeState;
use crate::secured_commands::SecuredCommandEncoder;

/// Cycles in a row the observer may predict through a set missing a frame (or with a
/// rejected one) before the cycle counts as without a set.
pub const MAX_BRIDGED_CYCLES: u32 = 2;

/// The longest gap between sets the observer predicts through (1 s at 500 Hz); after a
/// longer one it starts again from rest.
pub const MAX_PREDICTED_PERIODS: u32 = 500;

/// The daemon's state machine: the heartbeat's `SUSPD_STATE` table (waiting for sensors,
/// active, failsafe, shutdown).
pub use suspension_dbc::SuspdState as DaemonState;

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

/// Status periods without a valid VEHICLE_SPEED frame before the observer falls back to its
/// configured speed (the frame comes every status period: 100 ms at 500 Hz).
pub const SPEED_TIMEOUT_PERIODS: u32 = 5;

/// Where the observer's speed comes from, when that changes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedSource {
    /// VEHICLE_SPEED frames, at this speed (m/s).
    Bus(f64),
    /// None for [`SPEED_TIMEOUT_PERIODS`] status periods: `observer.fallback_speed` (m/s).
    Fallback(f64),
}

/// Counts of every fault kind since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultCounters {
    counts: [u64; FaultKind::ALL.len()],
}

impl Default for FaultCounters {
    fn default() -> Self {
        FaultCounters {
            counts: [0; FaultKind::ALL.len()],
        }
    }
}

impl FaultCounters {
    /// One more of this kind.
    pub fn add(&mut self, kind: FaultKind) {
        self.counts[kind.index()] = self.counts[kind.index()].saturating_add(1);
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
    /// Its COMMAND frames (with SecOC on, its one authenticated frame).
    pub command_frames: CommandFrames,
    /// Heartbeat and fault-counter frames, on status cycles.
    pub status_frames: Option<[CanFrame; 2]>,
    /// The answer to a resynchronisation request received since the last cycle (SecOC).
    pub sync_response: Option<CanFrame>,
    /// State after this cycle.
    pub state: DaemonState,
    /// Whether a fresh valid set was used this cycle.
    pub fresh: bool,
}

/// What the law decided in a cycle, before it is encoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The command.
    pub command: Command,
    /// Whether a fresh valid set was used.
    pub fresh: bool,
}

/// The control core.
#[derive(Debug)]
pub struct ControllerCore {
    config: CoreConfig,
    law: Box<dyn ControlLaw>,
    assembler: StateAssembler,
    /// The STATE group's positions made relative to the road's slow mean, when asked.
    relative: Option<RelativeState>,
    state_counter: Option<u8>,
    sensors: SensorAssembler,
    observer: Option<Observer>,
    observer_change: Change,
    observer_counter: Option<u8>,
    observer_step: u32,
    /// Control periods since the estimate last moved on (suspd's own count).
    periods_since_estimate: u32,
    estimate_sink: Option<EstimateSink>,
    speed_rx: E2eReceiver,
    since_speed: u32,
    speed_from_bus: bool,
    speed_change: Option<SpeedSource>,
    bridged: u32,
    bridged_cycles: u64,
    encoder: CommandEncoder,
    secured: Option<SecuredCommandEncoder>,
    sync_rx: E2eReceiver,
    sync_response: Option<CanFrame>,
    state: DaemonState,
    latest: Option<Measurement>,
    fresh: bool,
    stale_cycles: u32,
    good_run: u32,
    faults: FaultCounters,
    faults_since_heartbeat: u16,
    /// What the last heartbeat reported, for when it was not sent.
    faults_in_last_heartbeat: u16,
    overruns: u64,
    failsafe_entries: u64,
    failsafe_exits: u64,
    cycle: u64,
    heartbeat_e2e: E2eSender,
    fault_e2e: E2eSender,
    fault_rotation: usize,
    emu_status: E2eReceiver,
}

impl ControllerCore {
    /// A core running `law`.
    pub fn new(law: Box<dyn ControlLaw>, config: CoreConfig) -> Self {
        ControllerCore {
            config,
            law,
            assembler: StateAssembler::new(config.e2e),
            relative: None,
            state_counter: None,
            sensors: SensorAssembler::sensors(config.e2e),
            observer: None,
            observer_change: Change::None,
            observer_counter: None,
            observer_step: 0,
            periods_since_estimate: 0,
            estimate_sink: None,
            speed_rx: E2eReceiver::new(config.e2e),
            since_speed: 0,
            speed_from_bus: false,
            speed_change: None,
            bridged: 0,
            bridged_cycles: 0,
            encoder: CommandEncoder::new(),
            secured: None,
            sync_rx: E2eReceiver::new(config.e2e),
            sync_response: None,
            state: DaemonState::WaitingForSensors,
            latest: None,
            fresh: false,
            stale_cycles: 0,
            good_run: 0,
            faults: FaultCounters::default(),
            faults_since_heartbeat: 0,
            faults_in_last_heartbeat: 0,
            overruns: 0,
            failsafe_entries: 0,
            failsafe_exits: 0,
            cycle: 0,
            heartbeat_e2e: E2eSender::new(),
            fault_e2e: E2eSender::new(),
            fault_rotation: 0,
            emu_status: E2eReceiver::new(config.e2e),
        }
    }

    /// Runs the laws from the SENSOR group through `observer` instead of the STATE group.
    pub fn with_observer(mut self, observer: Observer) -> Self {
        self.observer = Some(observer);
        self
    }

    /// Gives the laws the STATE group's true state with its positions relative to the road's
    /// slow mean, as the observer's are ([`RelativeState`]).
    pub fn with_relative_state(mut self, relative: RelativeState) -> Self {
        self.relative = Some(relative);
        self
    }

    /// Sends authenticated commands (SecOC) instead of the plain COMMAND frames, and answers
    /// the actuators' resynchronisation requests.
    pub fn with_secoc(mut self, encoder: SecuredCommandEncoder) -> Self {
        self.secured = Some(encoder);
        self
    }

    /// The SecOC trip counter, when commands are authenticated.
    pub fn secoc_trip(&self) -> Option<u32> {
        self.secured.as_ref().map(SecuredCommandEncoder::trip)
    }

    /// The answer to a resynchronisation request, if one is waiting: a runtime that waits
    /// for sets sends it at once; otherwise it goes with the next cycle's output.
    pub fn take_sync_response(&mut self) -> Option<CanFrame> {
        self.sync_response.take()
    }

    /// Whether the SecOC freshness of this trip ran out (no command goes out).
    pub fn secoc_exhausted(&self) -> bool {
        self.secured
            .as_ref()
            .is_some_and(SecuredCommandEncoder::exhausted)
    }

    /// Every estimate the observer makes from now on also goes to `sink`.
    pub fn log_estimates(&mut self, sink: EstimateSink) {
        self.estimate_sink = Some(sink);
    }

    /// The estimate log's sink, taken back (to close the log and read its drops).
    pub fn take_estimate_sink(&mut self) -> Option<EstimateSink> {
        self.estimate_sink.take()
    }

    /// Swaps in a newly designed observer (SIGHUP reload); its estimate starts from rest.
    pub fn replace_observer(&mut self, observer: Observer) {
        self.observer = Some(observer);
        self.observer_counter = None;
    }

    /// The observer, when the laws run from the SENSOR group.
    pub fn observer(&self) -> Option<&Observer> {
        self.observer.as_ref()
    }

    /// The sensor the observer's innovation tests flagged or cleared since the last call,
    /// if any (the latest such change).
    pub fn take_observer_change(&mut self) -> Change {
        std::mem::replace(&mut self.observer_change, Change::None)
    }

    /// Cycles the observer predicted through a set missing a frame.
    pub fn bridged_cycles(&self) -> u64 {
        self.bridged_cycles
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

    /// Recoveries from failsafe to ACTIVE (each after its recovery run) since start.
    pub fn failsafe_exits(&self) -> u64 {
        self.failsafe_exits
    }

    /// Cycles run.
    pub fn cycles(&self) -> u64 {
        self.cycle
    }

    fn fault(&mut self, kind: FaultKind) {
        self.faults.add(kind);
        if let Some(bit) = 1u16.checked_shl(kind.index() as u32) {
            self.faults_since_heartbeat |= bit;
        }
    }

    /// What the bus delivered: a frame, or an error frame reporting a bus fault.
    pub fn on_event(&mut self, event: &BusEvent) -> Verdict {
        match event {
            BusEvent::Frame(frame) => self.on_frame(frame),
            BusEvent::Fault(fault) => {
                self.on_bus_fault(fault);
                Verdict::Ignored
            }
        }
    }

    /// A received frame; returns what it did. Frames that are not of the database (29-bit,
    /// remote, unknown ids) and damaged ones are counted and rejected; STATE frames feed
    /// the measurement; the emulator's status is acted on after the same checks.
    pub fn on_frame(&mut self, frame: &CanFrame) -> Verdict {
        let verdict = match Message::from_frame(frame) {
            Ok(Message::EmuStatus(status)) => self.on_emulator_status(&status),
            Ok(Message::VehicleSpeed(speed)) => self.on_vehicle_speed(&speed),
            Ok(Message::SecocSyncRequest(request)) => self.on_sync_request(&request),
            Ok(message) if self.observer.is_some() => self.sensors.accept_message(&message),
            Ok(message) => self.assembler.accept_message(&message),
            Err(e) => Verdict::Rejected(decode_fault(&e)),
        };
        match verdict {
            Verdict::Complete => {
                if self.observer.is_none() {
                    self.latest = self.take_state();
                } else if let Some((older, counter)) = self.sensors.take_displaced() {
                    // Two sets before one cycle: the older one is a reading of the car a
                    // period earlier, so the observer takes it now rather than losing it.
                    self.observe(&older, counter);
                }
                self.fresh = true;
            }
            Verdict::Rejected(kind) => self.fault(kind),
            Verdict::Accepted | Verdict::Ignored => {}
        }
        verdict
    }

    /// The complete STATE set, in the laws' frame when asked.
    fn take_state(&mut self) -> Option<Measurement> {
        let (set, counter) = self.assembler.take_counted().0?;
        let Some(relative) = self.relative.as_mut() else {
            return Some(set);
        };
        let modulus = suspension_dbc::e2e::COUNTER_MODULUS;
        let periods = self.state_counter.map_or(1, |last| {
            match (counter + modulus - last % modulus) % modulus {
                0 => u32::from(modulus),
                d => u32::from(d),
            }
        });
        self.state_counter = Some(counter);
        Some(relative.apply(&set, periods))
    }

    /// The emulator's status, once it has passed E2E and range checks. Only one thing in it
    /// moves the state machine: a road reported FINISHED parks an ACTIVE core in waiting
    /// for sensors (no fault: the bench's run is over), so the next run starts clean. It
    /// never leaves FAILSAFE: the recovery run of good cycles still applies.
    fn on_emulator_status(&mut self, status: &EmuStatus) -> Verdict {
        if let Err(kind) = check_payload(&mut self.emu_status, EmuStatus::SPEC, status.bytes()) {
            return Verdict::Rejected(kind);
        }
        if status.emu_run_state_value() == Some(EmuRunState::Finished)
            && self.state == DaemonState::Active
        {
            self.state = DaemonState::WaitingForSensors;
            self.stale_cycles = 0;
            self.latest = None;
            if let Some(o) = &mut self.observer {
                o.reset();
            }
            self.observer_counter = None;
        }
        Verdict::Ignored
    }

    /// A resynchronisation request, once it has passed E2E and range checks: answered in the
    /// next cycle's output (one answer a cycle, the newest request's) when SecOC is on; a
    /// request whose authenticator fails is counted as BAD_MAC and not answered.
    fn on_sync_request(&mut self, request: &SecocSyncRequest) -> Verdict {
        let Some(secured) = self.secured.as_mut() else {
            return Verdict::Ignored;
        };
        if let Err(kind) = check_payload(&mut self.sync_rx, SecocSyncRequest::SPEC, request.bytes())
        {
            return Verdict::Rejected(kind);
        }
        match secured.answer(request) {
            Ok(response) => {
                self.sync_response = Some(response);
                Verdict::Ignored
            }
            Err(_) => Verdict::Rejected(FaultKind::BadMac),
        }
    }

    /// The vehicle speed, once it has passed E2E and range checks: the observer's gains
    /// follow it (the nearest speed of its table).
    fn on_vehicle_speed(&mut self, frame: &VehicleSpeed) -> Verdict {
        if let Err(kind) = check_payload(&mut self.speed_rx, VehicleSpeed::SPEC, frame.bytes()) {
            return Verdict::Rejected(kind);
        }
        let speed = frame.vehicle_speed();
        if !self.set_speed(speed) {
            return Verdict::Ignored;
        }
        self.since_speed = 0;
        if !self.speed_from_bus {
            self.speed_from_bus = true;
            self.speed_change = Some(SpeedSource::Bus(speed));
        }
        Verdict::Ignored
    }

    /// One cycle of the speed's age: after [`SPEED_TIMEOUT_PERIODS`] status periods
    /// without a frame (or from the start), the observer's configured speed.
    fn age_speed(&mut self) {
        let fallback = match (&self.observer, &self.relative) {
            (Some(observer), _) => observer.fallback_speed(),
            (None, Some(relative)) => relative.fallback_speed(),
            (None, None) => return,
        };
        self.since_speed = self.since_speed.saturating_add(1);
        let limit = SPEED_TIMEOUT_PERIODS * self.config.status_period_cycles.max(1);
        if self.since_speed == limit {
            self.set_speed(fallback);
            self.speed_from_bus = false;
            self.speed_change = Some(SpeedSource::Fallback(fallback));
        }
    }

    /// The observer's gains, or the relative state's road break, at `speed`; false when
    /// nothing here follows the speed.
    fn set_speed(&mut self, speed: f64) -> bool {
        if let Some(observer) = self.observer.as_mut() {
            observer.set_speed(speed);
        }
        if let Some(relative) = self.relative.as_mut() {
            relative.set_speed(speed);
        }
        self.observer.is_some() || self.relative.is_some()
    }

    /// Where the observer's speed came from, if that changed since the last call.
    pub fn take_speed_change(&mut self) -> Option<SpeedSource> {
        self.speed_change.take()
    }

    /// A CAN error frame: each class it reports is counted; bus-off sends the core to
    /// failsafe (from waiting too: the bus must prove itself with a recovery run).
    pub fn on_bus_fault(&mut self, fault: &CanFault) {
        for kind in fault_kinds(fault) {
            self.fault(kind);
        }
        if fault.has(canbus::FaultClass::BusOff) {
            self.good_run = 0;
            self.fresh = false;
            if matches!(
                self.state,
                DaemonState::Active | DaemonState::WaitingForSensors
            ) {
                self.enter_failsafe();
            }
        }
    }

    fn enter_failsafe(&mut self) {
        self.failsafe_entries += 1;
        self.law.reset();
        self.state = DaemonState::Failsafe;
    }

    /// Whether a complete valid set arrived since the last cycle.
    pub fn has_fresh_set(&self) -> bool {
        self.fresh
    }

    /// Frame-triggered: the cycle about to run comes `periods` control periods after the
    /// last, with no set between. The periods before it count as cycles without a set, so
    /// its decision weighs the whole silence (a failsafe once it reaches the timeout).
    pub fn note_silent_periods(&mut self, periods: u32) {
        for _ in 1..periods {
            self.fresh = false;
            self.advance_state();
        }
        self.periods_since_estimate = self
            .periods_since_estimate
            .saturating_add(periods.saturating_sub(1));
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
            // A cycle or two without a set (sets late, or in pairs off a bridge) pause the
            // recovery run; only what ACTIVE would call silence ends it. Reset at every
            // stale cycle, a bus delivering pairs could never leave failsafe.
            if self.stale_cycles >= self.config.sensor_timeout_cycles {
                self.good_run = 0;
            }
            if self.state != DaemonState::WaitingForSensors {
                self.fault(FaultKind::SensorTimeout);
            }
        }
        match self.state {
            DaemonState::WaitingForSensors if self.fresh => self.state = DaemonState::Active,
            DaemonState::Active if self.stale_cycles >= self.config.sensor_timeout_cycles => {
                self.enter_failsafe()
            }
            DaemonState::Failsafe if self.good_run >= self.config.recovery_cycles => {
                self.state = DaemonState::Active;
                self.failsafe_exits += 1;
            }
            _ => {}
        }
    }

    /// One control cycle, `dt` seconds after the last: [`Self::decide`] then [`Self::emit`].
    pub fn cycle(&mut self, dt: f64) -> CycleOutput {
        let decision = self.decide(dt);
        self.emit(decision)
    }

    /// The first half of a cycle: the state machine moves on and the law runs (zero force
    /// unless ACTIVE).
    pub fn decide(&mut self, dt: f64) -> Decision {
        self.age_speed();
        self.periods_since_estimate = self.periods_since_estimate.saturating_add(1);
        if self.observer.is_some() {
            self.fresh = self.estimate();
        }
        let fresh = self.fresh;
        self.advance_state();
        let command = match (self.state, self.latest) {
            (DaemonState::Active, Some(m)) => self.law.step(&m, dt),
            _ => Command::ZERO_FORCE,
        };
        if let Some(o) = &mut self.observer {
            o.set_input(&command);
        }
        self.fresh = false;
        Decision { command, fresh }
    }

    /// The observer's cycle; whether it counts as a cycle with a set: a complete set the
    /// sensors left can observe the car with, or one missing a frame, predicted through for
    /// at most [`MAX_BRIDGED_CYCLES`] in a row. Before the first set there is nothing to
    /// predict from.
    fn estimate(&mut self) -> bool {
        let (reading, partial) = self.sensors.take_counted();
        match reading {
            Some((y, counter)) => {
                self.bridged = 0;
                self.observe(&y, counter) == EstimateStatus::Updated
            }
            // A set missing a frame: the car has moved on a period, so the estimate is
            // predicted through it. A set that has not come at all is late, not lost: the
            // estimate waits for it (the set's counter says how far to predict then).
            None if partial && self.latest.is_some() && self.bridged < MAX_BRIDGED_CYCLES => {
                let Some(observer) = self.observer.as_mut() else {
                    return false;
                };
                let estimate = observer.step(None);
                self.latest = Some(estimate.measurement);
                self.observer_counter = self
                    .observer_counter
                    .map(|c| (c + 1) % suspension_dbc::e2e::COUNTER_MODULUS);
                self.observer_step = self.observer_step.wrapping_add(1);
                self.periods_since_estimate = 0;
                if let Some(sink) = &mut self.estimate_sink {
                    sink.push(EstimateRow {
                        step: self.observer_step,
                        status: estimate.status,
                        state: estimate.measurement.state_vector(),
                    });
                }
                self.bridged += 1;
                self.bridged_cycles += 1;
                true
            }
            None => false,
        }
    }

    /// One reading through the observer (with the last command as its input), as many
    /// periods after the estimate's as its E2E counter is past the last one's: the
    /// estimate becomes the latest measurement, and a sensor its tests flag is counted.
    fn observe(&mut self, set: &SensorSet, counter: u8) -> EstimateStatus {
        let Some(observer) = self.observer.as_mut() else {
            return EstimateStatus::Unobservable;
        };
        let modulus = suspension_dbc::e2e::COUNTER_MODULUS;
        // The counter says the step modulo 15; suspd's own count of periods since the
        // estimate last moved says which: the step of that residue nearest to it. After a
        // gap of 100 ms the estimate is predicted through 50 periods, not 5.
        let elapsed = std::mem::take(&mut self.periods_since_estimate);
        let periods = self.observer_counter.map_or(1, |last| {
            let residue = u32::from((counter + modulus - last % modulus) % modulus);
            let m = u32::from(modulus);
            let wraps = ((f64::from(elapsed) - f64::from(residue)) / f64::from(m))
                .round()
                .max(0.0) as u32;
            residue + m * wraps
        });
        self.observer_counter = Some(counter);
        // A gap longer than the filter can predict through: it starts again from rest.
        let periods = if periods > MAX_PREDICTED_PERIODS {
            observer.reset();
            1
        } else {
            periods
        };
        let estimate = observer.step_after(&set.reading, periods);
        self.latest = Some(estimate.measurement);
        self.observer_step = set.step;
        if let Some(sink) = &mut self.estimate_sink {
            sink.push(EstimateRow {
                step: set.step,
                status: estimate.status,
                state: estimate.measurement.state_vector(),
            });
        }
        if estimate.change != Change::None {
            self.observer_change = estimate.change;
        }
        if let Change::Flagged(_) | Change::Frozen(_) | Change::Inconsistent(_) = estimate.change {
            self.fault(FaultKind::SensorFlagged);
        }
        estimate.status
    }

    /// The second half: the decision encoded into COMMAND frames, and the status frames on
    /// status cycles.
    pub fn emit(&mut self, decision: Decision) -> CycleOutput {
        let command_frames = self.command_frames(&decision.command);
        let status_frames = (self.cycle % u64::from(self.config.status_period_cycles.max(1)) == 0)
            .then(|| self.status_frames());
        self.cycle += 1;
        CycleOutput {
            command: decision.command,
            command_frames,
            status_frames,
            sync_response: self.sync_response.take(),
            state: self.state,
            fresh: decision.fresh,
        }
    }

    /// The last `unsent` of this cycle's command frames (corners, seat) never reached the
    /// bus: their E2E counters are taken back, so the actuators see no counter jump.
    pub fn commands_not_sent(&mut self, unsent: usize) {
        match self.secured.as_mut() {
            Some(secured) if unsent >= 1 => secured.unsend(),
            Some(_) => {}
            None => self.encoder.unsend(unsent),
        }
    }

    fn command_frames(&mut self, command: &Command) -> CommandFrames {
        match self.secured.as_mut() {
            Some(secured) => CommandFrames::secured(secured.encode(command)),
            None => {
                let [corners, seat] = self.encoder.encode(command);
                CommandFrames::plain(corners, seat)
            }
        }
    }

    /// The last `unsent` status frames (heartbeat, fault counts) never reached the bus:
    /// their counters are taken back, and what they carried goes in the next ones.
    pub fn status_not_sent(&mut self, unsent: usize) {
        if unsent >= 1 {
            self.fault_e2e.unsend();
            self.fault_rotation = self.fault_rotation.saturating_sub(1);
        }
        if unsent >= 2 {
            self.heartbeat_e2e.unsend();
            self.faults_since_heartbeat |= self.faults_in_last_heartbeat;
        }
    }

    /// The heartbeat and the next fault-counter frame.
    pub fn status_frames(&mut self) -> [CanFrame; 2] {
        let mut hb = SuspdHeartbeat::new();
        hb.set_suspd_state_value(self.state);
        hb.set_control_law_value(self.law.name());
        hb.set_active_faults_saturating(f64::from(self.faults_since_heartbeat));
        hb.set_overruns_saturating(self.overruns as f64);
        hb.set_failsafe_entries_saturating(self.failsafe_entries as f64);
        self.heartbeat_e2e
            .protect(SuspdHeartbeat::SPEC, hb.bytes_mut());
        self.faults_in_last_heartbeat = std::mem::take(&mut self.faults_since_heartbeat);
        let kind = FaultKind::ALL[self.fault_rotation % FaultKind::ALL.len()];
        self.fault_rotation += 1;
        let mut fc = SuspdFaultCounts::new();
        let count = self.faults.get(kind) as f64;
        match kind {
            FaultKind::BadCrc => fc.set_fault_count_bad_crc_saturating(count),
            FaultKind::BadLength => fc.set_fault_count_bad_length_saturating(count),
            FaultKind::CounterRepeat => fc.set_fault_count_counter_repeat_saturating(count),
            FaultKind::CounterJump => fc.set_fault_count_counter_jump_saturating(count),
            FaultKind::OutOfRange => fc.set_fault_count_out_of_range_saturating(count),
            FaultKind::SensorTimeout => fc.set_fault_count_sensor_timeout_saturating(count),
            FaultKind::UnknownId => fc.set_fault_count_unknown_id_saturating(count),
            FaultKind::Overrun => fc.set_fault_count_overrun_saturating(count),
            FaultKind::BusOff => fc.set_fault_count_bus_off_saturating(count),
            FaultKind::ErrorPassive => fc.set_fault_count_error_passive_saturating(count),
            FaultKind::NoAck => fc.set_fault_count_no_ack_saturating(count),
            FaultKind::Controller => fc.set_fault_count_controller_saturating(count),
            FaultKind::BusError => fc.set_fault_count_bus_error_saturating(count),
            FaultKind::SensorFlagged => fc.set_fault_count_sensor_flagged_saturating(count),
            FaultKind::BadMac => fc.set_fault_count_bad_mac_saturating(count),
        };
        // The multiplexor after the value: the saturating setters select their own.
        fc.set_fault_kind_value(kind);
        self.fault_e2e
            .protect(SuspdFaultCounts::SPEC, fc.bytes_mut());
        [hb.to_frame(), fc.to_frame()]
    }

    /// Stops: the zero-force command to send last.
    pub fn shutdown(&mut self) -> CommandFrames {
        self.state = DaemonState::Shutdown;
        self.command_frames(&Command::ZERO_FORCE)
    }
}
