//! Codec errors: every bad frame or bad value is a value, never a panic.

/// A frame that cannot be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The id is not in the database.
    #[error("unknown CAN id {0:#05x}")]
    UnknownId(u16),
    /// The payload length differs from the database's.
    #[error("{message}: payload of {actual} bytes, expected {expected}")]
    WrongLength {
        /// Message name.
        message: &'static str,
        /// Length in the database.
        expected: usize,
        /// Length received.
        actual: usize,
    },
}

/// A value that cannot be encoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// The physical value lies outside the signal's range (or is not finite).
    #[error("{signal} = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Signal name.
        signal: &'static str,
        /// Value given.
        value: f64,
        /// Lowest allowed.
        min: f64,
        /// Highest allowed.
        max: f64,
    },
    /// The multiplexor currently selects other signals.
    #[error("{message}: {signal} is not selected by the multiplexor; set it first")]
    NotSelected {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
    },
    /// No signal of that name in the message.
    #[error("{message} has no signal {signal}")]
    UnknownSignal {
        /// Message name.
        message: &'static str,
        /// Name asked for.
        signal: String,
    },
}
