//! Bus specifications as users write them: `vcan0`, `can0`, `udp:LOCAL,PEER`.

use std::net::SocketAddr;
use std::str::FromStr;

use crate::transport::{BusError, Transport};
use crate::udp::{UdpConfig, UdpTransport};

/// Which bus to open.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusSpec {
    /// A SocketCAN interface by name.
    SocketCan(String),
    /// CAN over UDP (cannelloni v2).
    Udp(UdpConfig),
}

fn bad(spec: &str, reason: impl Into<String>) -> BusError {
    BusError::BadSpec {
        spec: spec.to_string(),
        reason: reason.into(),
    }
}

impl FromStr for BusSpec {
    type Err = BusError;

    fn from_str(spec: &str) -> Result<Self, BusError> {
        if let Some(rest) = spec.strip_prefix("udp:") {
            let (local, peer) = rest
                .split_once(',')
                .ok_or_else(|| bad(spec, "expected udp:LOCAL_ADDR:PORT,PEER_ADDR:PORT"))?;
            let addr = |s: &str, what: &str| {
                SocketAddr::from_str(s.trim())
                    .map_err(|_| bad(spec, format!("{what} address {s:?} is not ADDR:PORT")))
            };
            return Ok(Self::Udp(UdpConfig::new(
                addr(local, "local")?,
                addr(peer, "peer")?,
            )));
        }
        let valid_iface = !spec.is_empty()
            && spec.len() < 16
            && spec
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
        if !valid_iface {
            return Err(bad(
                spec,
                "expected a CAN interface name (can0, vcan0) or udp:LOCAL,PEER",
            ));
        }
        Ok(Self::SocketCan(spec.to_string()))
    }
}

impl std::fmt::Display for BusSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::SocketCan(iface) => f.write_str(iface),
            Self::Udp(c) => write!(f, "udp:{},{}", c.local, c.peer),
        }
    }
}

/// Opens the bus a specification names.
pub fn open(spec: &BusSpec) -> Result<Box<dyn Transport>, BusError> {
    match spec {
        BusSpec::SocketCan(iface) => open_socketcan(iface),
        BusSpec::Udp(config) => Ok(Box::new(UdpTransport::open(*config)?)),
    }
}

/// Opens the bus a specification names, refusing a SocketCAN interface that is down (a
/// socket on it opens, but every write fails until it is up).
pub fn open_up(spec: &BusSpec) -> Result<Box<dyn Transport>, BusError> {
    let bus = open(spec)?;
    if let BusSpec::SocketCan(iface) = spec {
        if link_is_up(iface) == Some(false) {
            return Err(BusError::LinkDown {
                iface: iface.clone(),
            });
        }
    }
    Ok(bus)
}

/// Whether a network interface is administratively up (IFF_UP in
/// `/sys/class/net/IFACE/flags`); `None` when that cannot be read.
pub fn link_is_up(iface: &str) -> Option<bool> {
    const IFF_UP: u32 = 0x1;
    let text = std::fs::read_to_string(format!("/sys/class/net/{iface}/flags")).ok()?;
    let flags = u32::from_str_radix(text.trim().trim_start_matches("0x"), 16).ok()?;
    Some(flags & IFF_UP != 0)
}

#[cfg(target_os = "linux")]
fn open_socketcan(iface: &str) -> Result<Box<dyn Transport>, BusError> {
    Ok(Box::new(crate::socketcan::SocketCanTransport::open(iface)?))
}

#[cfg(not(target_os = "linux"))]
fn open_socketcan(iface: &str) -> Result<Box<dyn Transport>, BusError> {
    Err(BusError::Unsupported(format!(
        "{iface}: SocketCAN exists on Linux only; use udp:LOCAL,PEER"
    )))
}
