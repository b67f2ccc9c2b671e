//! The plant's side of the wire: its state as STATE frames or its sensors as SENSOR frames,
//! and COMMAND frames in.
//!
//! The four frames of one group and step share one COUNTER value (each message has its own
//! E2E sender, all sent once per step). Values beyond a signal's range saturate at it and are
//! counted.

use canbus::{CanFrame, CanId};
use suspension_dbc::e2e::{E2eConfig, E2eReceiver, E2eSender};
use suspension_dbc::{
    CmdMode, Message, MessageSpec, SensorBodyMotion, SensorHubAccel, SensorRideHeight, SensorSeat,
    StateBodyPos, StateBodyVel, StateWheelPos, StateWheelVel,
};

use crate::actuator::{ActuatorCommand, CornerMode};
use crate::model::{State, DOF, HEAVE, PITCH, ROLL, SEAT};
use crate::sensors::Sensed;

/// STATE frames from the plant state.
#[derive(Debug, Clone, Default)]
pub struct StateEncoder {
    senders: [E2eSender; 4],
    saturated: u64,
}

impl StateEncoder {
    /// Counters from 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Signal values clipped to their range so far.
    pub fn saturated(&self) -> u64 {
        self.saturated
    }

    fn fill(&mut self, spec: &'static MessageSpec, values: [f64; 4], index: usize) -> CanFrame {
        fill(spec, &values, &mut self.senders[index], &mut self.saturated)
    }

    /// The four STATE frames of one step.
    pub fn encode(&mut self, x: &State) -> [CanFrame; 4] {
        let w = |i: usize| x[i];
        [
            self.fill(
                StateBodyPos::SPEC,
                [x[HEAVE], x[PITCH], x[ROLL], x[SEAT]],
                0,
            ),
            self.fill(
                StateBodyVel::SPEC,
                [x[DOF + HEAVE], x[DOF + PITCH], x[DOF + ROLL], x[DOF + SEAT]],
                1,
            ),
            self.fill(StateWheelPos::SPEC, [w(0), w(1), w(2), w(3)], 2),
            self.fill(
                StateWheelVel::SPEC,
                [w(DOF), w(DOF + 1), w(DOF + 2), w(DOF + 3)],
                3,
            ),
        ]
    }
}

/// One frame of a measurement group: `values` in the message's signal order (COUNTER and
/// CHECKSUM aside), each clipped to its range (`saturated` counts those that were).
fn fill(
    spec: &'static MessageSpec,
    values: &[f64],
    sender: &mut E2eSender,
    saturated: &mut u64,
) -> CanFrame {
    let mut payload = [0u8; 8];
    let signals = spec
        .signals
        .iter()
        .filter(|s| s.name != "COUNTER" && s.name != "CHECKSUM");
    for (signal, &v) in signals.zip(values) {
        let clipped = if v.is_finite() {
            v.clamp(signal.min, signal.max)
        } else {
            0.0
        };
        if clipped != v {
            *saturated += 1;
        }
        // Clipped into range, no multiplexor: cannot fail.
        let _ = signal.set(&mut payload, spec, clipped);
    }
    sender.protect(spec, &mut payload);
    CanFrame::from_payload(CanId::Standard(spec.id), payload)
}

/// SENSOR frames from a sample of the chassis sensors.
#[derive(Debug, Clone, Default)]
pub struct SensorEncoder {
    senders: [E2eSender; 4],
    saturated: u64,
}

impl SensorEncoder {
    /// Counters from 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Signal values clipped to their range so far.
    pub fn saturated(&self) -> u64 {
        self.saturated
    }

    /// The four SENSOR frames of one step.
    pub fn encode(&mut self, s: &Sensed) -> [CanFrame; 4] {
        let [a, b, c, d] = &mut self.senders;
        let n = &mut self.saturated;
        [
            fill(SensorRideHeight::SPEC, &s.deflection, a, n),
            fill(SensorHubAccel::SPEC, &s.hub_accel, b, n),
            fill(
                SensorBodyMotion::SPEC,
                &[s.body_accel, s.pitch_rate, s.roll_rate, s.seat_accel],
                c,
                n,
            ),
            fill(SensorSeat::SPEC, &[s.seat_deflection], d, n),
        ]
    }
}

/// COMMAND frames in: a command is complete when the corner and seat frames of one counter
/// value have both passed E2E.
#[derive(Debug, Clone)]
pub struct CommandDecoder {
    corners: E2eReceiver,
    seat: E2eReceiver,
    pending: Option<(u8, CornerMode, [f64; 4])>,
    pending_seat: Option<(u8, f64)>,
    rejected: u64,
}

/// What one received frame did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandVerdict {
    /// A complete valid command.
    Command(ActuatorCommand),
    /// Valid, waiting for its partner.
    Partial,
    /// Failed length, E2E or range checks.
    Rejected,
    /// Not a command frame.
    Ignored,
}

impl CommandDecoder {
    /// With the receivers' E2E settings.
    pub fn new(e2e: E2eConfig) -> Self {
        CommandDecoder {
            corners: E2eReceiver::new(e2e),
            seat: E2eReceiver::new(e2e),
            pending: None,
            pending_seat: None,
            rejected: 0,
        }
    }

    /// Frames rejected so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Checks one frame.
    pub fn accept(&mut self, id: u16, data: &[u8]) -> CommandVerdict {
        let message = match Message::decode(id, data) {
            Ok(m @ (Message::SuspCmdCorners(_) | Message::SuspCmdSeat(_))) => m,
            Ok(_) | Err(suspension_dbc::DecodeError::UnknownId(_)) => {
                return CommandVerdict::Ignored
            }
            Err(_) => {
                self.rejected += 1;
                return CommandVerdict::Rejected;
            }
        };
        let spec = message.spec();
        let receiver = if matches!(message, Message::SuspCmdCorners(_)) {
            &mut self.corners
        } else {
            &mut self.seat
        };
        let counter = match receiver.check(spec, message.bytes()) {
            Ok(c) if spec.first_out_of_range(message.bytes()).is_none() => c,
            _ => {
                self.rejected += 1;
                return CommandVerdict::Rejected;
            }
        };
        match message {
            Message::SuspCmdCorners(f) => {
                let (mode, values) = match f.cmd_mode_value() {
                    Some(CmdMode::Force) => (
                        CornerMode::Force,
                        [
                            f.cmd_force_fl(),
                            f.cmd_force_fr(),
                            f.cmd_force_rl(),
                            f.cmd_force_rr(),
                        ],
                    ),
                    Some(CmdMode::Damping) => (
                        CornerMode::Damping,
                        [
                            f.cmd_damping_fl(),
                            f.cmd_damping_fr(),
                            f.cmd_damping_rl(),
                            f.cmd_damping_rr(),
                        ],
                    ),
                    None => {
                        self.rejected += 1;
                        return CommandVerdict::Rejected;
                    }
                };
                self.pending = Some((counter, mode, values.map(|v| v.unwrap_or(0.0))));
            }
            Message::SuspCmdSeat(f) => self.pending_seat = Some((counter, f.cmd_force_seat())),
            _ => return CommandVerdict::Ignored,
        }
        match (self.pending, self.pending_seat) {
            (Some((a, mode, corners)), Some((b, seat))) if a == b => {
                self.pending = None;
                self.pending_seat = None;
                CommandVerdict::Command(ActuatorCommand {
                    mode,
                    corners,
                    seat,
                })
            }
            _ => CommandVerdict::Partial,
        }
    }
}
