//! A bus that stops taking or giving frames is an outage, logged when it starts and when it
//! ends (its length and the failed operations), not once a cycle.

use canbus::BusError;

/// Which way the bus failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Writing COMMAND and status frames.
    Send,
    /// Reading the measurement frames.
    Receive,
}

impl Direction {
    /// For the log.
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Send => "bus send",
            Direction::Receive => "bus receive",
        }
    }
}

/// An outage's start or end, for the log.
#[derive(Debug, Clone, PartialEq)]
pub enum OutageEvent {
    /// The first failure after working operations.
    Started {
        /// Which way.
        direction: Direction,
        /// The first error.
        error: String,
    },
    /// The first working operation after failures.
    Ended {
        /// Which way.
        direction: Direction,
        /// From the first failure to now, ms.
        lasted_ms: f64,
        /// Operations that failed meanwhile.
        failures: u64,
    },
}

/// One direction's outage state.
#[derive(Debug, Clone)]
pub struct Outage {
    direction: Direction,
    since_ns: Option<u64>,
    failures: u64,
    outages: u64,
}

impl Outage {
    /// Working, no outage so far.
    pub fn new(direction: Direction) -> Self {
        Outage {
            direction,
            since_ns: None,
            failures: 0,
            outages: 0,
        }
    }

    /// An operation failed at `now_ns` (CLOCK_MONOTONIC): the start of an outage, or one more
    /// failure in it.
    pub fn failed(&mut self, now_ns: u64, error: &BusError) -> Option<OutageEvent> {
        self.failures += 1;
        if self.since_ns.is_some() {
            return None;
        }
        self.since_ns = Some(now_ns);
        self.outages += 1;
        Some(OutageEvent::Started {
            direction: self.direction,
            error: error.to_string(),
        })
    }

    /// An operation worked at `now_ns`: the end of the outage, if there was one.
    pub fn worked(&mut self, now_ns: u64) -> Option<OutageEvent> {
        let since = self.since_ns.take()?;
        let failures = std::mem::take(&mut self.failures);
        Some(OutageEvent::Ended {
            direction: self.direction,
            lasted_ms: now_ns.saturating_sub(since) as f64 / 1e6,
            failures,
        })
    }

    /// Whether the bus is failing this way now.
    pub fn ongoing(&self) -> bool {
        self.since_ns.is_some()
    }

    /// Outages so far.
    pub fn count(&self) -> u64 {
        self.outages
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn down() -> BusError {
        BusError::LinkDown {
            iface: "vcan0".into(),
        }
    }

    #[test]
    fn an_outage_is_told_once_when_it_starts_and_once_when_it_ends() {
        let mut outage = Outage::new(Direction::Send);
        assert_eq!(outage.worked(0), None);
        let started = outage.failed(1_000_000, &down());
        assert_eq!(
            started,
            Some(OutageEvent::Started {
                direction: Direction::Send,
                error: "vcan0 is down (ip link set up vcan0)".into()
            })
        );
        for cycle in 1..500u64 {
            assert_eq!(outage.failed(1_000_000 + cycle * 2_000_000, &down()), None);
        }
        assert!(outage.ongoing());
        let ended = outage.worked(1_001_000_000);
        assert_eq!(
            ended,
            Some(OutageEvent::Ended {
                direction: Direction::Send,
                lasted_ms: 1000.0,
                failures: 500
            })
        );
        assert_eq!(outage.worked(1_003_000_000), None);
        assert!(!outage.ongoing());
        outage.failed(2_000_000_000, &down());
        assert_eq!(outage.count(), 2);
    }
}
