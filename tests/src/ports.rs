//! Loopback UDP ports for the bench's processes. A port taken by binding port 0 and letting
//! it go can be handed to the next socket bound to port 0 anywhere before the child process
//! binds it ("Address already in use" in a CI run). These come from below the kernel's
//! ephemeral range (net.ipv4.ip_local_port_range starts at 32768 by default), which port 0
//! never hands out, and each call in a process moves on past the last call's.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicU16, Ordering};

/// The range the ports come from.
const FIRST: u16 = 20_000;
const END: u16 = 32_000;

/// Two loopback addresses free now.
pub fn loopback_udp_pair() -> std::io::Result<(SocketAddr, SocketAddr)> {
    // Processes start apart from each other (by pid), then step on.
    static NEXT: AtomicU16 = AtomicU16::new(0);
    let span = END - FIRST;
    let start = (std::process::id() % u32::from(span / 64)) as u16 * 64;
    let mut found = Vec::with_capacity(2);
    for _ in 0..span {
        let offset = start.wrapping_add(NEXT.fetch_add(1, Ordering::Relaxed)) % span;
        let port = FIRST + offset;
        if let Ok(socket) = UdpSocket::bind(("127.0.0.1", port)) {
            found.push(socket.local_addr()?);
            if found.len() == 2 {
                return Ok((found[0], found[1]));
            }
        }
    }
    Err(std::io::Error::new(
        std::io::ErrorKind::AddrInUse,
        format!("no two free loopback UDP ports in {FIRST}..{END}"),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_are_free_distinct_and_never_repeat_in_a_process() {
        let mut seen = std::collections::HashSet::new();
        for _ in 0..50 {
            let (a, b) = loopback_udp_pair().unwrap();
            assert!(a.port() < 32_768 && b.port() < 32_768);
            assert!(seen.insert(a) && seen.insert(b), "{a} or {b} again");
        }
    }
}
