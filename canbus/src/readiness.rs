//! Waiting for a socket to become readable, to the microsecond: a ppoll(2) with the exact
//! timeout before each read. A receive timeout (SO_RCVTIMEO) is kept in scheduler ticks, so
//! a 1.7 ms wait could last 4 ms or more and make a real-time reader late.

use std::io;
use std::os::fd::AsFd;
use std::time::Duration;

use nix::poll::{PollFd, PollFlags};

/// Waits up to `timeout` for `socket` to have data; `Ok(false)` when the time ran out. A
/// zero timeout checks and returns at once. A signal ends the wait early with
/// `Ok(false)`, so the caller's loop sees its stop flag.
pub(crate) fn wait_readable(socket: &impl AsFd, timeout: Duration) -> io::Result<bool> {
    let mut fds = [PollFd::new(socket.as_fd(), PollFlags::POLLIN)];
    match poll(&mut fds, timeout) {
        Ok(n) => Ok(n > 0),
        Err(nix::errno::Errno::EINTR) => Ok(false),
        Err(e) => Err(e.into()),
    }
}

#[cfg(target_os = "linux")]
fn poll(fds: &mut [PollFd<'_>], timeout: Duration) -> nix::Result<i32> {
    let timeout = nix::sys::time::TimeSpec::from_duration(timeout);
    nix::poll::ppoll(fds, Some(timeout), None)
}

#[cfg(not(target_os = "linux"))]
fn poll(fds: &mut [PollFd<'_>], timeout: Duration) -> nix::Result<i32> {
    // poll(2) counts in milliseconds: round up, so a wait is never cut short.
    let ms = u16::try_from(timeout.as_micros().div_ceil(1000)).unwrap_or(u16::MAX);
    nix::poll::poll(fds, nix::poll::PollTimeout::from(ms))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::UdpSocket;
    use std::time::Instant;

    #[test]
    fn a_short_wait_ends_on_time_and_data_ends_it_at_once() {
        let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let started = Instant::now();
        assert!(!wait_readable(&socket, Duration::from_micros(1_700)).expect("waited"));
        let waited = started.elapsed();
        // Not cut short.
        assert!(waited >= Duration::from_micros(1_700), "{waited:?}");
        let sender = UdpSocket::bind("127.0.0.1:0").expect("bind");
        sender
            .send_to(b"x", socket.local_addr().expect("addr"))
            .expect("sent");
        assert!(wait_readable(&socket, Duration::from_secs(5)).expect("waited"));
        assert!(wait_readable(&socket, Duration::ZERO).expect("checked"));
    }
}
