//! SocketCAN (`can0`, `vcan0`): the real path, Linux only.
//!
//! Receive timestamps come from the kernel (SO_TIMESTAMPNS) on CLOCK_REALTIME. Error frames
//! are subscribed to and delivered as [`BusEvent::Fault`]. The socket takes CAN FD frames
//! too (CAN_RAW_FD_FRAMES): on an interface with the CAN FD MTU (72) they are sent and
//! received; on a classic one (MTU 16) the kernel refuses to send them.

use std::io;
use std::os::fd::OwnedFd;
use std::time::Duration;

use socketcan::{EmbeddedFrame, Socket, SocketOptions};

use crate::frame::{BusEvent, CanFault, CanFilter, CanFrame, CanId, FdFlags, Received};
use crate::readiness::wait_readable;
use crate::transport::{BusError, Transport, TransportStats};

/// Writes wait at most this long for room in the transmit queue.
const WRITE_TIMEOUT: Duration = Duration::from_millis(10);

/// A raw CAN socket bound to one interface.
#[derive(Debug)]
pub struct SocketCanTransport {
    socket: socketcan::CanFdSocket,
    iface: String,
    /// As last set, for [`Transport::rebind`]; empty: everything.
    filters: Vec<CanFilter>,
    stats: std::sync::Arc<Counters>,
}

#[derive(Debug, Default)]
struct Counters {
    sent: std::sync::atomic::AtomicU64,
    received: std::sync::atomic::AtomicU64,
}

fn map_io(iface: &str, context: &str, e: io::Error) -> BusError {
    match e.raw_os_error() {
        // ENXIO: a send on a socket whose interface was deleted (it is bound to nothing).
        Some(libc::ENODEV | libc::ENXIO) => BusError::NoSuchInterface {
            iface: iface.to_string(),
        },
        Some(libc::ENETDOWN) => BusError::LinkDown {
            iface: iface.to_string(),
        },
        Some(libc::ENOBUFS) => BusError::TxQueueFull {
            iface: iface.to_string(),
        },
        _ if e.kind() == io::ErrorKind::WouldBlock || e.kind() == io::ErrorKind::TimedOut => {
            BusError::TxQueueFull {
                iface: iface.to_string(),
            }
        }
        _ => BusError::io(format!("{iface}: {context}"), e),
    }
}

/// A raw socket's receive buffer. vcan delivers a burst at memory speed, and at the default
/// (net.core.rmem_default, 208 KiB: some 200 CAN FD frames) a reader held up for a few
/// milliseconds in an emulated VM lost frames without a word (an authenticated command among
/// them, which stalled a lockstep run).
const RECV_BUFFER_BYTES: usize = 1 << 20;

/// [`RECV_BUFFER_BYTES`], past net.core.rmem_max where permitted (CAP_NET_ADMIN), else as
/// much as rmem_max allows; a socket that refuses both keeps the default.
fn enlarge_recv_buffer(socket: &socket2::Socket) {
    use nix::sys::socket::{setsockopt, sockopt};
    if setsockopt(socket, sockopt::RcvBufForce, &RECV_BUFFER_BYTES).is_err() {
        let _ = socket.set_recv_buffer_size(RECV_BUFFER_BYTES);
    }
}

impl SocketCanTransport {
    /// Opens a raw socket on `iface` with kernel RX timestamps and error frames enabled.
    pub fn open(iface: &str) -> Result<Self, BusError> {
        let socket = socketcan::CanFdSocket::open(iface).map_err(|e| map_io(iface, "open", e))?;
        socket
            .set_recv_timestamp(true)
            .map_err(|e| map_io(iface, "enable RX timestamps", e))?;
        socket
            .set_error_filter_accept_all()
            .map_err(|e| map_io(iface, "subscribe to error frames", e))?;
        socket
            .set_write_timeout(WRITE_TIMEOUT)
            .map_err(|e| map_io(iface, "set write timeout", e))?;
        enlarge_recv_buffer(socket.as_raw_socket());
        Ok(Self {
            socket,
            iface: iface.to_string(),
            filters: Vec::new(),
            stats: Default::default(),
        })
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    fn to_socketcan(frame: &CanFrame) -> Result<socketcan::CanAnyFrame, BusError> {
        let id: socketcan::Id = match frame.id() {
            CanId::Standard(id) => socketcan::StandardId::new(id)
                .map(socketcan::Id::Standard)
                .ok_or_else(|| BusError::Unsupported(format!("standard id {id:#x}")))?,
            CanId::Extended(id) => socketcan::ExtendedId::new(id)
                .map(socketcan::Id::Extended)
                .ok_or_else(|| BusError::Unsupported(format!("extended id {id:#x}")))?,
        };
        let built = match frame.fd_flags() {
            Some(flags) => socketcan::CanFdFrame::with_flags(
                id,
                frame.data(),
                socketcan::id::FdFlags::from_bits_truncate(flags.bits()),
            )
            .map(socketcan::CanAnyFrame::from),
            None if frame.is_remote() => {
                socketcan::CanFrame::new_remote(id, frame.dlc()).map(socketcan::CanAnyFrame::from)
            }
            None => socketcan::CanFrame::new(id, frame.data()).map(socketcan::CanAnyFrame::from),
        };
        built.ok_or_else(|| BusError::Unsupported(format!("frame {frame:?}")))
    }

    fn our_id(id: socketcan::Id) -> CanId {
        match id {
            socketcan::Id::Standard(id) => CanId::Standard(id.as_raw()),
            socketcan::Id::Extended(id) => CanId::Extended(id.as_raw()),
        }
    }

    /// The event a kernel frame is; `None` for one this crate cannot represent.
    fn from_socketcan(frame: &socketcan::CanAnyFrame) -> Option<BusEvent> {
        let built = match frame {
            socketcan::CanAnyFrame::Error(e) => {
                let mut data = [0u8; 8];
                let bytes = e.data();
                data.get_mut(..bytes.len())?.copy_from_slice(bytes);
                return Some(BusEvent::Fault(CanFault::new(e.error_bits(), data)));
            }
            socketcan::CanAnyFrame::Normal(f) => CanFrame::new(Self::our_id(f.id()), f.data()),
            socketcan::CanAnyFrame::Remote(f) => CanFrame::remote(Self::our_id(f.id()), f.dlc()),
            socketcan::CanAnyFrame::Fd(f) => CanFrame::new_fd(
                Self::our_id(f.id()),
                f.data(),
                FdFlags::from_bits(f.flags().bits()),
            ),
        };
        // The kernel hands out only lengths the formats have.
        built.ok().map(BusEvent::Frame)
    }
}

impl Transport for SocketCanTransport {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let frame = Self::to_socketcan(frame)?;
        self.socket
            .write_frame(&frame)
            .map_err(|e| map_io(&self.iface, "write", e))?;
        self.stats
            .sent
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Ok(())
    }

    fn send_fault(&mut self, fault: &CanFault) -> Result<(), BusError> {
        let frame = socketcan::CanErrorFrame::new_error(fault.class_bits(), fault.data())
            .map_err(|e| BusError::Unsupported(format!("error frame {fault:?}: {e}")))?;
        self.socket
            .write_frame(&socketcan::CanAnyFrame::Error(frame))
            .map_err(|e| map_io(&self.iface, "write", e))?;
        self.stats
            .sent
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Ok(())
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Received>, BusError> {
        // The socket blocks; it is read only once ppoll says a frame is queued, and only
        // one handle receives, so the read cannot then block.
        if !wait_readable(&self.socket, timeout).map_err(|e| map_io(&self.iface, "wait", e))? {
            return Ok(None);
        }
        match self.socket.read_frame_with_timestamp() {
            Ok((frame, timestamp)) => {
                let Some(event) = Self::from_socketcan(&frame) else {
                    return Ok(None);
                };
                self.stats
                    .received
                    .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                Ok(Some(Received {
                    event,
                    kernel_timestamp: Some(timestamp),
                }))
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(map_io(&self.iface, "read", e)),
        }
    }

    fn set_filters(&mut self, filters: &[CanFilter]) -> Result<(), BusError> {
        self.filters = filters.to_vec();
        let result = if filters.is_empty() {
            self.socket.set_filter_accept_all()
        } else {
            let kernel: Vec<socketcan::CanFilter> = filters
                .iter()
                .map(|f| socketcan::CanFilter::new(f.id, f.mask))
                .collect();
            self.socket.set_filters(&kernel)
        };
        result.map_err(|e| map_io(&self.iface, "set filters", e))
    }

    fn try_clone(&self) -> Result<Box<dyn Transport>, BusError> {
        let dup = self
            .socket
            .as_raw_socket()
            .try_clone()
            .map_err(|e| map_io(&self.iface, "clone socket", e))?;
        Ok(Box::new(Self {
            socket: socketcan::CanFdSocket::from(OwnedFd::from(dup)),
            iface: self.iface.clone(),
            filters: self.filters.clone(),
            stats: std::sync::Arc::clone(&self.stats),
        }))
    }

    fn rebind(&mut self) -> Result<(), BusError> {
        let addr = socketcan::CanAddr::from_iface(&self.iface)
            .map_err(|e| map_io(&self.iface, "look up", e))?;
        self.socket
            .as_raw_socket()
            .bind(&addr.into_sock_addr())
            .map_err(|e| map_io(&self.iface, "bind", e))?;
        // The interface's going away is still pending on the socket (ENODEV) and would fail
        // its next write: it is told already.
        let _ = self.socket.as_raw_socket().take_error();
        // The kernel dropped the filters with the old interface.
        let filters = std::mem::take(&mut self.filters);
        self.set_filters(&filters)
    }

    fn stats(&self) -> TransportStats {
        use std::sync::atomic::Ordering::Relaxed;
        TransportStats {
            frames_sent: self.stats.sent.load(Relaxed),
            frames_received: self.stats.received.load(Relaxed),
            packets_lost: None,
            malformed: 0,
        }
    }

    fn describe(&self) -> String {
        self.iface.clone()
    }
}
