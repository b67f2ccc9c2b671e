//! STATE frames in, COMMAND frames out, through the generated codec and E2E protection.
//!
//! A measurement is complete when the four STATE frames of one step (one COUNTER value)
//! have each passed the length, CHECKSUM, COUNTER and range checks. Every rejected frame is
//! reported by kind, as the fault-counter frame counts them.

use canbus::{CanFrame, CanId};
use suspension_dbc::e2e::{E2eConfig, E2eError, E2eReceiver, E2eSender};
use suspension_dbc::{
    CmdMode, DecodeError, Message, StateBodyPos, StateBodyVel, StateWheelPos, StateWheelVel,
    SuspCmdCorners, SuspCmdSeat,
};

use crate::measurement::{Command, CornerMode, Measurement};

/// Why a frame was rejected (the DBC's FAULT_KIND values).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultKind {
    /// CHECKSUM wrong.
    BadCrc,
    /// Payload length wrong.
    BadLength,
    /// COUNTER repeated.
    CounterRepeat,
    /// COUNTER jumped, or the sender is resynchronising.
    CounterJump,
    /// A signal outside its range (COUNTER 15 included).
    OutOfRange,
    /// No complete valid sensor set in time.
    SensorTimeout,
    /// Id not in the database, or not a STATE frame.
    UnknownId,
    /// Control cycle missed its deadline.
    Overrun,
}

impl FaultKind {
    /// Every kind, in FAULT_KIND order.
    pub const ALL: [FaultKind; 8] = [
        FaultKind::BadCrc,
        FaultKind::BadLength,
        FaultKind::CounterRepeat,
        FaultKind::CounterJump,
        FaultKind::OutOfRange,
        FaultKind::SensorTimeout,
        FaultKind::UnknownId,
        FaultKind::Overrun,
    ];

    /// Index in FAULT_KIND.
    pub fn index(self) -> usize {
        FaultKind::ALL.iter().position(|k| *k == self).unwrap_or(0)
    }
}

fn e2e_fault(e: E2eError) -> FaultKind {
    match e {
        E2eError::BadChecksum { .. } => FaultKind::BadCrc,
        E2eError::InvalidCounter => FaultKind::OutOfRange,
        E2eError::Repeated(_) => FaultKind::CounterRepeat,
        E2eError::Jump(_) | E2eError::Resynchronising { .. } => FaultKind::CounterJump,
    }
}

/// What one received frame did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Accepted; the set is not complete yet.
    Accepted,
    /// Accepted, and it completed the set of this counter value.
    Complete(Measurement),
    /// Rejected.
    Rejected(FaultKind),
    /// Another node's frame (commands, status): not for the measurement.
    Ignored,
}

/// Builds measurements from STATE frames.
#[derive(Debug, Clone)]
pub struct StateAssembler {
    receivers: [E2eReceiver; 4],
    counters: [Option<u8>; 4],
    current: Measurement,
}

const STATE_IDS: [u16; 4] = [
    StateBodyPos::ID,
    StateBodyVel::ID,
    StateWheelPos::ID,
    StateWheelVel::ID,
];

impl StateAssembler {
    /// With the receivers' E2E settings.
    pub fn new(e2e: E2eConfig) -> Self {
        StateAssembler {
            receivers: std::array::from_fn(|_| E2eReceiver::new(e2e)),
            counters: [None; 4],
            current: Measurement::default(),
        }
    }

    /// Forgets partial sets and every sender's history.
    pub fn reset(&mut self) {
        self.receivers.iter_mut().for_each(E2eReceiver::reset);
        self.counters = [None; 4];
    }

    /// Checks one frame and folds it into the set.
    pub fn accept(&mut self, id: u16, data: &[u8]) -> Verdict {
        let Some(slot) = STATE_IDS.iter().position(|s| *s == id) else {
            return match Message::decode(id, data) {
                Err(DecodeError::UnknownId(_)) => Verdict::Rejected(FaultKind::UnknownId),
                _ => Verdict::Ignored,
            };
        };
        let message = match Message::decode(id, data) {
            Ok(m) => m,
            Err(DecodeError::WrongLength { .. }) => return Verdict::Rejected(FaultKind::BadLength),
            Err(DecodeError::UnknownId(_)) => return Verdict::Rejected(FaultKind::UnknownId),
        };
        let spec = message.spec();
        let counter = match self.receivers[slot].check(spec, message.bytes()) {
            Ok(c) => c,
            Err(e) => return Verdict::Rejected(e2e_fault(e)),
        };
        if spec.first_out_of_range(message.bytes()).is_some() {
            return Verdict::Rejected(FaultKind::OutOfRange);
        }
        let m = &mut self.current;
        match message {
            Message::StateBodyPos(f) => {
                m.heave = f.body_heave();
                m.pitch = f.body_pitch();
                m.roll = f.body_roll();
                m.seat = f.seat_heave();
            }
            Message::StateBodyVel(f) => {
                m.heave_rate = f.body_heave_rate();
                m.pitch_rate = f.body_pitch_rate();
                m.roll_rate = f.body_roll_rate();
                m.seat_rate = f.seat_heave_rate();
            }
            Message::StateWheelPos(f) => {
                m.wheel = [
                    f.wheel_heave_fl(),
                    f.wheel_heave_fr(),
                    f.wheel_heave_rl(),
                    f.wheel_heave_rr(),
                ];
            }
            Message::StateWheelVel(f) => {
                m.wheel_rate = [
                    f.wheel_heave_rate_fl(),
                    f.wheel_heave_rate_fr(),
                    f.wheel_heave_rate_rl(),
                    f.wheel_heave_rate_rr(),
                ];
            }
            _ => return Verdict::Ignored,
        }
        self.counters[slot] = Some(counter);
        if self.counters.iter().all(|c| *c == Some(counter)) {
            self.counters = [None; 4];
            Verdict::Complete(self.current)
        } else {
            Verdict::Accepted
        }
    }
}

/// Encodes commands into the two COMMAND frames with E2E protection.
#[derive(Debug, Clone, Default)]
pub struct CommandEncoder {
    corners: E2eSender,
    seat: E2eSender,
}

fn frame(id: u16, payload: [u8; 8]) -> CanFrame {
    CanFrame::from_payload(CanId::Standard(id), payload)
}

impl CommandEncoder {
    /// Counters from 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// The corner and seat frames of a command; values beyond the signal ranges saturate.
    pub fn encode(&mut self, command: &Command) -> [CanFrame; 2] {
        let mut corners = SuspCmdCorners::new();
        let spec = SuspCmdCorners::SPEC;
        let signals: [&str; 4] = match command.mode {
            CornerMode::Force => {
                corners.set_cmd_mode_value(CmdMode::Force);
                [
                    "CMD_FORCE_FL",
                    "CMD_FORCE_FR",
                    "CMD_FORCE_RL",
                    "CMD_FORCE_RR",
                ]
            }
            CornerMode::Damping => {
                corners.set_cmd_mode_value(CmdMode::Damping);
                [
                    "CMD_DAMPING_FL",
                    "CMD_DAMPING_FR",
                    "CMD_DAMPING_RL",
                    "CMD_DAMPING_RR",
                ]
            }
        };
        for (name, value) in signals.iter().zip(command.corners) {
            let signal = spec
                .signal(name)
                .unwrap_or_else(|| unreachable!("{name} is in the DBC"));
            let v = if value.is_finite() {
                value.clamp(signal.min, signal.max)
            } else {
                0.0
            };
            // In range and selected by the mode just set: cannot fail.
            let _ = signal.set(corners.bytes_mut(), spec, v);
        }
        self.corners.protect(spec, corners.bytes_mut());
        let mut seat = SuspCmdSeat::new();
        let seat_signal = SuspCmdSeat::SPEC
            .signal("CMD_FORCE_SEAT")
            .unwrap_or_else(|| unreachable!("in the DBC"));
        let v = if command.seat.is_finite() {
            command.seat.clamp(seat_signal.min, seat_signal.max)
        } else {
            0.0
        };
        let _ = seat.set_cmd_force_seat(v);
        self.seat.protect(SuspCmdSeat::SPEC, seat.bytes_mut());
        [
            frame(SuspCmdCorners::ID, *corners.bytes()),
            frame(SuspCmdSeat::ID, *seat.bytes()),
        ]
    }
}
