//! An in-process bus over crossbeam channels, for deterministic tests: every frame one port
//! sends reaches every other port (not the sender, as on SocketCAN without own-message echo),
//! in send order.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, RwLock};
use std::time::Duration;

use crossbeam_channel::{Receiver, RecvTimeoutError, Sender};

use crate::frame::{accepted_by, BusEvent, CanFault, CanFilter, CanFrame, Received};
use crate::transport::{BusError, Transport, TransportStats};

#[derive(Debug)]
struct Member {
    port: usize,
    inbox: Sender<Received>,
}

#[derive(Debug, Default)]
struct Hub {
    members: RwLock<Vec<Member>>,
    next_port: AtomicUsize,
}

impl Hub {
    fn deliver(&self, from: Option<usize>, event: BusEvent) {
        let received = Received {
            event,
            kernel_timestamp: None,
        };
        let members = self.members.read().unwrap_or_else(|p| p.into_inner());
        for member in members.iter().filter(|m| Some(m.port) != from) {
            // A port whose every handle is gone simply stops listening.
            let _ = member.inbox.send(received);
        }
    }
}

/// The bus itself; ports attach to it.
#[derive(Debug, Clone, Default)]
pub struct InProcessBus {
    hub: Arc<Hub>,
}

impl InProcessBus {
    /// An empty bus.
    pub fn new() -> Self {
        Self::default()
    }

    /// A new port on the bus.
    pub fn port(&self) -> InProcessPort {
        let port = self.hub.next_port.fetch_add(1, Ordering::Relaxed);
        let (inbox, rx) = crossbeam_channel::unbounded();
        self.hub
            .members
            .write()
            .unwrap_or_else(|p| p.into_inner())
            .push(Member { port, inbox });
        InProcessPort {
            port,
            hub: Arc::clone(&self.hub),
            rx,
            filters: Vec::new(),
            counters: Arc::default(),
        }
    }

    /// Delivers an error frame to every port, as a controller would report a bus fault.
    pub fn inject_fault(&self, fault: CanFault) {
        self.hub.deliver(None, BusEvent::Fault(fault));
    }
}

#[derive(Debug, Default)]
struct Counters {
    sent: AtomicU64,
    received: AtomicU64,
}

/// One node's attachment to an [`InProcessBus`].
#[derive(Debug)]
pub struct InProcessPort {
    port: usize,
    hub: Arc<Hub>,
    rx: Receiver<Received>,
    filters: Vec<CanFilter>,
    counters: Arc<Counters>,
}

impl Transport for InProcessPort {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        self.hub.deliver(Some(self.port), BusEvent::Frame(*frame));
        self.counters.sent.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    fn send_fault(&mut self, fault: &CanFault) -> Result<(), BusError> {
        self.hub.deliver(Some(self.port), BusEvent::Fault(*fault));
        self.counters.sent.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Received>, BusError> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            let received = match self.rx.recv_timeout(left) {
                Ok(r) => r,
                Err(RecvTimeoutError::Timeout) => return Ok(None),
                Err(RecvTimeoutError::Disconnected) => return Err(BusError::Closed),
            };
            let wanted = match &received.event {
                BusEvent::Frame(f) => accepted_by(&self.filters, f),
                BusEvent::Fault(_) => true,
            };
            if wanted {
                self.counters.received.fetch_add(1, Ordering::Relaxed);
                return Ok(Some(received));
            }
        }
    }

    fn set_filters(&mut self, filters: &[CanFilter]) -> Result<(), BusError> {
        self.filters = filters.to_vec();
        Ok(())
    }

    fn try_clone(&self) -> Result<Box<dyn Transport>, BusError> {
        Ok(Box::new(InProcessPort {
            port: self.port,
            hub: Arc::clone(&self.hub),
            rx: self.rx.clone(),
            filters: self.filters.clone(),
            counters: Arc::clone(&self.counters),
        }))
    }

    fn stats(&self) -> TransportStats {
        TransportStats {
            frames_sent: self.counters.sent.load(Ordering::Relaxed),
            frames_received: self.counters.received.load(Ordering::Relaxed),
            packets_lost: None,
            malformed: 0,
        }
    }

    fn describe(&self) -> String {
        format!("in-process port {}", self.port)
    }
}
