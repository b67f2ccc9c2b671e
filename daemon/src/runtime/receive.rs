//! Reading the bus: each frame or error frame stamped on receipt, frames of the measurement
//! group suspd does not read (STATE or SENSOR) noticed once, receive errors reported once each. At a fixed rate a receive thread reads
//! and queues to the control thread; frame-triggered, the control thread reads itself, so
//! no thread hand-off sits between a set's last frame and its command.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime};

use canbus::{BusEvent, Transport};
use crossbeam_channel::{Sender, TrySendError};
use suspension_dbc::{FrameGroup, Message};

use super::outage::{Direction, Outage};
use super::{clock, Telemetry};

/// A frame or error frame with its receive times.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stamped {
    pub(crate) event: BusEvent,
    /// Kernel RX timestamp (SO_TIMESTAMPNS) on SocketCAN, else the receive time; both
    /// CLOCK_REALTIME.
    pub(crate) stamp: SystemTime,
    /// Receive time on CLOCK_MONOTONIC, for phase alignment.
    pub(crate) mono_ns: u64,
}

/// The receiving end of the bus.
pub(crate) struct BusReader {
    rx: Box<dyn Transport>,
    telemetry: Sender<Telemetry>,
    outage: Outage,
    unread_group: FrameGroup,
    unread_group_seen: bool,
    rebinding: Option<Rebinding>,
}

/// The interface went away (a SocketCAN socket is then bound to nothing, and its clone,
/// the control thread's sender, with it): it is bound again by name, tried at once and
/// then after waits that double up to [`REBIND_BACKOFF_CAP`].
#[derive(Debug, Clone, Copy)]
struct Rebinding {
    next_try_ns: u64,
    wait: Duration,
}

/// The first wait between attempts to bind to a missing interface again.
const REBIND_BACKOFF_FIRST: Duration = Duration::from_millis(5);
/// The longest.
pub(crate) const REBIND_BACKOFF_CAP: Duration = Duration::from_millis(50);

impl BusReader {
    /// A reader for a suspd that reads the `read` group (STATE or SENSOR).
    pub(crate) fn new(
        rx: Box<dyn Transport>,
        telemetry: Sender<Telemetry>,
        read: FrameGroup,
    ) -> Self {
        Self {
            rx,
            telemetry,
            outage: Outage::new(Direction::Receive),
            unread_group: if read == FrameGroup::Sensor {
                FrameGroup::State
            } else {
                FrameGroup::Sensor
            },
            unread_group_seen: false,
            rebinding: None,
        }
    }

    /// With the interface gone: one attempt to bind to it again, when due.
    fn try_rebind(&mut self) {
        let Some(r) = self.rebinding else { return };
        let now = clock::monotonic_ns();
        if now < r.next_try_ns {
            return;
        }
        if self.rx.rebind().is_ok() {
            self.rebinding = None;
            let _ = self.telemetry.try_send(Telemetry::Rebound);
        } else {
            self.rebinding = Some(Rebinding {
                next_try_ns: now + r.wait.as_nanos() as u64,
                wait: (r.wait * 2).min(REBIND_BACKOFF_CAP),
            });
        }
    }

    /// The next frame or error frame within `timeout`. Receive errors are an outage, told
    /// when it starts and when it ends; each is followed by a 10 ms pause, so a failed bus
    /// does not spin.
    pub(crate) fn next(&mut self, timeout: Duration) -> Option<Stamped> {
        self.try_rebind();
        // While rebinding, wake up in time for the next attempt.
        let timeout = match self.rebinding {
            Some(r) => timeout.min(r.wait),
            None => timeout,
        };
        let received = self.rx.recv_timeout(timeout);
        if let Err(canbus::BusError::NoSuchInterface { .. }) = &received {
            self.rebinding.get_or_insert(Rebinding {
                next_try_ns: clock::monotonic_ns(),
                wait: REBIND_BACKOFF_FIRST,
            });
        }
        // A timeout ends nothing: a link that went down reports it once, then is silent.
        let event = match &received {
            Ok(Some(_)) => self.outage.worked(clock::monotonic_ns()),
            Ok(None) => None,
            Err(e) => self.outage.failed(clock::monotonic_ns(), e),
        };
        if let Some(event) = event {
            let _ = self.telemetry.try_send(Telemetry::Outage(event));
        }
        match received {
            Ok(Some(r)) => {
                let stamp = r.kernel_timestamp.unwrap_or_else(SystemTime::now);
                let mono_ns = clock::monotonic_ns();
                if let (false, Some(frame)) = (self.unread_group_seen, r.frame()) {
                    if let Ok(m) = Message::from_frame(frame) {
                        if m.spec().group == self.unread_group {
                            self.unread_group_seen = true;
                            let _ = self
                                .telemetry
                                .try_send(Telemetry::UnreadGroupSeen(m.spec().id, m.spec().group));
                        }
                    }
                }
                // Frames and error frames alike go to the loop: it counts and judges both.
                Some(Stamped {
                    event: r.event,
                    stamp,
                    mono_ns,
                })
            }
            Ok(None) => None,
            Err(_) => {
                std::thread::sleep(Duration::from_millis(10));
                None
            }
        }
    }
}

/// The receive thread of the fixed-rate loop: reads until `stop`, queueing every frame;
/// frames the full queue refuses are counted in `dropped`.
pub(crate) fn receive_loop(
    mut reader: BusReader,
    out: Sender<Stamped>,
    stop: Arc<AtomicBool>,
    dropped: Arc<AtomicU64>,
) {
    while !stop.load(Ordering::Relaxed) {
        if let Some(stamped) = reader.next(Duration::from_millis(50)) {
            if let Err(TrySendError::Full(_)) = out.try_send(stamped) {
                dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}
