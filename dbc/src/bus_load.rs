//! Worst-case bus load of the contract, computed from the database's frames and cycle times.
//!
//! A classic CAN frame with an 11-bit id and n data bytes takes at most 55 + 10·n bits on the
//! wire with bit stuffing and interframe space (Davis et al. 2007; can-utils' canframelen.h):
//! 135 bits for 8 bytes.

use crate::spec::{FrameGroup, MessageSpec, PAYLOAD_LEN};
use crate::MESSAGES;

/// Worst-case bits on the wire for a standard-id classic frame of `data_len` bytes.
pub const fn worst_case_frame_bits(data_len: usize) -> u32 {
    55 + 10 * data_len as u32
}

/// Which measurement group the emulator publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasurementGroup {
    /// The 16-state frames.
    State,
    /// The sensor frames.
    Sensor,
}

impl MeasurementGroup {
    /// Whether frames of `group` are on the bus with this measurement group published.
    pub fn includes(self, group: FrameGroup) -> bool {
        matches!(
            (self, group),
            (
                _,
                FrameGroup::Command | FrameGroup::Status | FrameGroup::Chassis
            ) | (MeasurementGroup::State, FrameGroup::State)
                | (MeasurementGroup::Sensor, FrameGroup::Sensor)
        )
    }
}

/// Frames per second of one message: control-cycle groups run at the control rate, status
/// frames at their own GenMsgCycleTime.
pub fn frame_rate_hz(spec: &MessageSpec, control_rate_hz: f64) -> f64 {
    match spec.group {
        FrameGroup::Status | FrameGroup::Chassis => 1000.0 / f64::from(spec.cycle_time_ms),
        _ => control_rate_hz,
    }
}

/// Worst-case bits per second of every frame on the bus with `group` published.
pub fn bits_per_second(group: MeasurementGroup, control_rate_hz: f64) -> f64 {
    MESSAGES
        .iter()
        .filter(|m| group.includes(m.group))
        .map(|m| f64::from(worst_case_frame_bits(PAYLOAD_LEN)) * frame_rate_hz(m, control_rate_hz))
        .sum()
}

/// Worst-case load (0..1 and beyond) at a control rate and bit rate, for the larger of the
/// STATE and SENSOR groups.
pub fn worst_case_load(control_rate_hz: f64, bitrate: f64) -> f64 {
    let state = bits_per_second(MeasurementGroup::State, control_rate_hz);
    let sensor = bits_per_second(MeasurementGroup::Sensor, control_rate_hz);
    state.max(sensor) / bitrate
}

/// The control rate the database's cycle times are written for.
pub fn default_control_rate_hz() -> f64 {
    MESSAGES
        .iter()
        .find(|m| m.group == FrameGroup::Command)
        .map(|m| 1000.0 / f64::from(m.cycle_time_ms))
        .unwrap_or(500.0)
}

/// The README's table: rows of control rates, columns of bit rates, worst-case load in %.
pub fn markdown_table(rates_hz: &[f64], bitrates: &[f64]) -> String {
    let mut out = String::from("| control rate |");
    for b in bitrates {
        out.push_str(&format!(" {} kbit/s |", b / 1000.0));
    }
    out.push_str("\n|---|");
    for _ in bitrates {
        out.push_str("---|");
    }
    out.push('\n');
    for r in rates_hz {
        out.push_str(&format!("| {r} Hz |"));
        for b in bitrates {
            out.push_str(&format!(" {:.1} % |", 100.0 * worst_case_load(*r, *b)));
        }
        out.push('\n');
    }
    out
}
