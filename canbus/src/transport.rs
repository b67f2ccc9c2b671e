//! The one trait every transport implements, and its errors.

use std::io;
use std::time::Duration;

use crate::frame::{CanFault, CanFilter, CanFrame, Received};

/// A bus I/O failure. CAN error frames are not errors: they arrive as
/// [`crate::BusEvent::Fault`].
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The named interface does not exist.
    #[error("CAN interface {iface} does not exist (for a virtual bus: ip link add dev {iface} type vcan && ip link set up {iface})")]
    NoSuchInterface {
        /// Interface name.
        iface: String,
    },
    /// The link is down; writes fail until it is up again.
    #[error("{iface} is down (ip link set up {iface})")]
    LinkDown {
        /// Interface name.
        iface: String,
    },
    /// The transmit queue is full (the bus is not draining).
    #[error("{iface}: transmit queue full")]
    TxQueueFull {
        /// Interface name.
        iface: String,
    },
    /// Every peer of an in-process bus is gone.
    #[error("in-process bus closed")]
    Closed,
    /// The transport cannot carry this frame.
    #[error("{0}")]
    Unsupported(String),
    /// A bus specification that does not parse.
    #[error("bad bus {spec:?}: {reason}")]
    BadSpec {
        /// What was given.
        spec: String,
        /// What is wrong.
        reason: String,
    },
    /// Any other operating-system error (in the message, not chained as a source, so it
    /// is printed once).
    #[error("{context}: {error}")]
    Io {
        /// What was being done.
        context: String,
        /// The OS error.
        error: io::Error,
    },
}

impl BusError {
    pub(crate) fn io(context: impl Into<String>, error: io::Error) -> Self {
        Self::Io {
            context: context.into(),
            error,
        }
    }
}

/// Counters every transport keeps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TransportStats {
    /// Frames handed to the bus.
    pub frames_sent: u64,
    /// Frames and faults delivered to the caller.
    pub frames_received: u64,
    /// Frames or packets known lost on the way (UDP: through seq_no), if the transport can tell.
    pub packets_lost: Option<u64>,
    /// Received units that did not parse and were dropped.
    pub malformed: u64,
}

/// Send and receive CAN frames.
///
/// "No frame this tick" is `Ok(None)`, not an error.
pub trait Transport: Send {
    /// Queues one frame for the bus.
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError>;

    /// Writes an error frame, as a controller driver reports a bus fault (SocketCAN: a
    /// CAN_ERR_FLAG frame on a raw socket; UDP: a cannelloni error frame). For bridges and
    /// fault-injection tests; a controller never sends one.
    fn send_fault(&mut self, fault: &CanFault) -> Result<(), BusError>;

    /// Pushes out frames a batching transport still holds.
    fn flush(&mut self) -> Result<(), BusError> {
        Ok(())
    }

    /// Writes frames that belong together (a cycle's set, a command pair) at once, with
    /// anything held before them: on UDP in as few packets as they fit, so the peer wakes
    /// once for them; elsewhere one write a frame.
    fn send_together(&mut self, frames: &[CanFrame]) -> Result<(), BusError> {
        self.send_together_counted(frames).map_err(|(_, e)| e)
    }

    /// [`Self::send_together`], saying on failure how many of `frames` (the first ones)
    /// reached the bus before it: a sender whose frames carry counters advances them only
    /// for those. A transport that holds frames overrides it.
    fn send_together_counted(&mut self, frames: &[CanFrame]) -> Result<(), (usize, BusError)> {
        for (i, f) in frames.iter().enumerate() {
            self.send(f).map_err(|e| (i, e))?;
        }
        self.flush().map_err(|e| (frames.len(), e))
    }

    /// Waits up to `timeout` for the next frame or fault.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Received>, BusError>;

    /// Receives only frames passing one of the filters; an empty list receives everything.
    /// Error frames are always delivered.
    fn set_filters(&mut self, filters: &[CanFilter]) -> Result<(), BusError>;

    /// A second handle on the same endpoint (for example one for a receive thread and one
    /// for a send thread). Only one handle should receive.
    fn try_clone(&self) -> Result<Box<dyn Transport>, BusError>;

    /// Binds the endpoint to its interface again, by name, with its filters: an interface
    /// deleted and created again (a new index) leaves a SocketCAN socket bound to nothing,
    /// its clones too, since they share it. Fails while the interface is missing. Nothing
    /// to do on other transports.
    fn rebind(&mut self) -> Result<(), BusError> {
        Ok(())
    }

    /// Counters of this endpoint (shared by its clones).
    fn stats(&self) -> TransportStats;

    /// A short description, e.g. `vcan0` or `udp:127.0.0.1:20000,127.0.0.1:20001`.
    fn describe(&self) -> String;
}
