//! Waiting for a can-utils reader to be listening: the kernel lists every CAN_RAW
//! receiver of an interface under /proc/net/can, so a test starts writing only once its
//! reader is there (a fixed sleep was too short in the emulated VM, and a reader that missed
//! frames waited for them for ever).

use std::time::{Duration, Instant};

/// The lists: all frames, a filter, a single standard id, a single extended id.
const LISTS: [&str; 4] = ["rcvlist_all", "rcvlist_fil", "rcvlist_sff", "rcvlist_eff"];

/// Receivers registered on `iface` now.
pub fn receivers(iface: &str) -> usize {
    LISTS
        .iter()
        .map(|list| {
            std::fs::read_to_string(format!("/proc/net/can/{list}"))
                .unwrap_or_else(|e| panic!("/proc/net/can/{list}: {e} (is the can module loaded?)"))
                .lines()
                .filter(|line| {
                    let mut tokens = line.split_whitespace();
                    tokens.next() == Some(iface) && tokens.count() >= 5
                })
                .count()
        })
        .sum()
}

/// Waits until `iface` has at least `count` receivers; panics after 30 s.
pub fn wait_for_receivers(iface: &str, count: usize) {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let now = receivers(iface);
        if now >= count {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "{iface}: {now} CAN receivers after 30 s, waiting for {count}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}
