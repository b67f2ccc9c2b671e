//! The systemd notification protocol, for `Type=notify` and `WatchdogSec=`: READY=1 once the
//! loop starts, WATCHDOG=1 keep-alives from the control loop itself (so a hung loop stops
//! them and systemd restarts the daemon), STOPPING=1 at shutdown. Without NOTIFY_SOCKET
//! (not started by systemd) every call does nothing.
//!
//! A datagram of a fixed message on a socket connected once at start: a keep-alive is one
//! send(2) and no allocation, which the control thread's zero-allocation rule needs.

use std::os::unix::net::UnixDatagram;
use std::time::Duration;

/// The daemon's end of the notification socket.
#[derive(Debug)]
pub struct Notifier {
    socket: Option<UnixDatagram>,
    /// How often a keep-alive is due: half the watchdog's timeout, if it is on for us.
    keep_alive: Option<Duration>,
    last_keep_alive_ns: u64,
}

fn connect(path: &str) -> std::io::Result<UnixDatagram> {
    let socket = UnixDatagram::unbound()?;
    match path.strip_prefix('@') {
        Some(name) => {
            use std::os::linux::net::SocketAddrExt;
            let addr = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes())?;
            socket.connect_addr(&addr)?;
        }
        None => socket.connect(path)?,
    }
    Ok(socket)
}

impl Notifier {
    /// From the environment systemd gives a service (NOTIFY_SOCKET, WATCHDOG_USEC and
    /// WATCHDOG_PID); a socket that cannot be connected is a warning, as `Err`.
    pub fn from_env() -> (Self, Option<String>) {
        let mut notifier = Notifier {
            socket: None,
            keep_alive: None,
            last_keep_alive_ns: 0,
        };
        let Ok(path) = std::env::var("NOTIFY_SOCKET") else {
            return (notifier, None);
        };
        match connect(&path) {
            Ok(socket) => notifier.socket = Some(socket),
            Err(e) => return (notifier, Some(format!("NOTIFY_SOCKET {path}: {e}"))),
        }
        let ours = std::env::var("WATCHDOG_PID")
            .ok()
            .and_then(|p| p.parse::<u32>().ok())
            .is_none_or(|pid| pid == std::process::id());
        let usec = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|u| u.parse::<u64>().ok())
            .filter(|u| *u > 0);
        if let (true, Some(usec)) = (ours, usec) {
            notifier.keep_alive = Some(Duration::from_micros(usec / 2));
        }
        (notifier, None)
    }

    fn send(&self, message: &[u8]) {
        if let Some(socket) = &self.socket {
            // A full or gone socket is systemd's problem; the loop does not wait for it.
            let _ = socket.send(message);
        }
    }

    /// The loop is about to start.
    pub fn ready(&self) {
        self.send(b"READY=1");
    }

    /// A control cycle ran at `now_ns` (CLOCK_MONOTONIC): a keep-alive when one is due.
    pub fn cycle(&mut self, now_ns: u64) {
        let Some(every) = self.keep_alive else {
            return;
        };
        if now_ns.saturating_sub(self.last_keep_alive_ns) >= every.as_nanos() as u64 {
            self.send(b"WATCHDOG=1");
            self.last_keep_alive_ns = now_ns;
        }
    }

    /// Shutting down.
    pub fn stopping(&self) {
        self.send(b"STOPPING=1");
    }

    /// The keep-alive interval, when systemd's watchdog is on for this process.
    pub fn keep_alive(&self) -> Option<Duration> {
        self.keep_alive
    }
}
