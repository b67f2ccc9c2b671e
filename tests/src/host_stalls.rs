//! Stalls of the host, measured beside a run: a thread per watched CPU, pinned to it and
//! above every process of the run at SCHED_FIFO where permitted, wakes each millisecond on
//! CLOCK_MONOTONIC and notes each wake-up more than a threshold late. Nothing in this
//! machine may preempt such a thread, so a late one means its CPU did not run at all: the
//! hypervisor took it (steal), not suspd or its peer.

use crate::realtime::{RealtimePlan, EMULATOR_PRIORITY};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use suspd::runtime::clock::{monotonic_ns, sleep_until_ns};

/// The probe's period, ns.
pub const PROBE_PERIOD_NS: u64 = 1_000_000;
/// A wake-up this late is a stall, ns.
pub const STALL_THRESHOLD_NS: u64 = 1_000_000;
/// Above the emulator's cycle thread, the highest of the run.
pub const PROBE_PRIORITY: u8 = EMULATOR_PRIORITY + 10;
/// Share of a run the host may stall before the run's timing says nothing about suspd.
pub const HOST_STALL_LIMIT: f64 = 0.02;

/// A wake-up that came late.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stall {
    /// The CPU watched.
    pub cpu: usize,
    /// When it was due, CLOCK_MONOTONIC ns.
    pub due_ns: u64,
    /// When it ran, CLOCK_MONOTONIC ns.
    pub woke_ns: u64,
}

impl Stall {
    /// How late, ns.
    pub fn late_ns(&self) -> u64 {
        self.woke_ns - self.due_ns
    }

    /// Whether the stall and the interval `[from_ns, to_ns]` share a moment.
    pub fn overlaps(&self, from_ns: u64, to_ns: u64) -> bool {
        self.due_ns <= to_ns && self.woke_ns >= from_ns
    }
}

/// What the probe saw.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct StallRecord {
    /// The CPUs watched.
    pub cpus: Vec<usize>,
    /// The probe threads' SCHED_FIFO priority; `None`: the default scheduler, where a late
    /// wake-up may be the run's own load and not the host's.
    pub fifo_priority: Option<u8>,
    /// Wake-ups, all CPUs.
    pub wake_ups: u64,
    /// The late ones, by time.
    pub stalls: Vec<Stall>,
}

impl StallRecord {
    /// Time lost to stalls, ns.
    pub fn stalled_ns(&self) -> u64 {
        self.stalls.iter().map(Stall::late_ns).sum()
    }

    /// The longest stall, ns.
    pub fn longest_ns(&self) -> u64 {
        self.stalls.iter().map(Stall::late_ns).max().unwrap_or(0)
    }

    /// Time lost to stalls, share of a run of `seconds`.
    pub fn stalled_share(&self, seconds: f64) -> f64 {
        self.stalled_ns() as f64 * 1e-9 / seconds
    }

    /// Why a run of `seconds` says nothing of suspd's timing, when the host stalled past
    /// [`HOST_STALL_LIMIT`] of it.
    pub fn too_busy(&self, seconds: f64) -> Option<String> {
        let share = self.stalled_share(seconds);
        (share > HOST_STALL_LIMIT).then(|| {
            format!(
                "the host stalled {:.2} % of the run (longest {:.1} ms; limit {:.0} %): the timing says nothing of suspd",
                share * 100.0,
                self.longest_ns() as f64 * 1e-6,
                HOST_STALL_LIMIT * 100.0
            )
        })
    }
}

/// One CPU's wake-ups and the late ones.
#[derive(Debug, Default)]
struct CpuWatch {
    wake_ups: u64,
    stalls: Vec<Stall>,
}

/// A running probe; [`StallProbe::stop`] ends it.
#[derive(Debug)]
pub struct StallProbe {
    stop: Arc<AtomicBool>,
    threads: Vec<(usize, JoinHandle<CpuWatch>)>,
    fifo_priority: Option<u8>,
}

impl StallProbe {
    /// Watches the CPU the run is pinned to, or every CPU this process may use when it is
    /// not pinned; at [`PROBE_PRIORITY`] when the plan runs at real-time priority.
    pub fn start(plan: &RealtimePlan) -> std::io::Result<Self> {
        let cpus = match plan.cpu {
            Some(cpu) => vec![cpu],
            None => suspd::runtime::realtime::allowed_cpus(),
        };
        let fifo_priority = plan.suspd_priority.map(|_| PROBE_PRIORITY);
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        for cpu in cpus {
            let stop = stop.clone();
            let (ready_tx, ready_rx) = std::sync::mpsc::channel();
            let thread = std::thread::Builder::new()
                .name(format!("stall-probe-{cpu}"))
                .spawn(move || {
                    let set_up = canbus::rt::pin_to_cpu(cpu).and_then(|()| match fifo_priority {
                        Some(p) => canbus::rt::set_fifo_priority(p),
                        None => Ok(()),
                    });
                    let failed = set_up.is_err();
                    let _ = ready_tx.send(set_up);
                    if failed {
                        return CpuWatch::default();
                    }
                    watch(cpu, &stop)
                })?;
            ready_rx
                .recv()
                .unwrap_or_else(|_| Err(std::io::Error::other("the probe thread ended")))?;
            threads.push((cpu, thread));
        }
        Ok(Self {
            stop,
            threads,
            fifo_priority,
        })
    }

    /// Ends the probe: its record, stalls by time.
    pub fn stop(self) -> StallRecord {
        self.stop.store(true, Ordering::Relaxed);
        let mut record = StallRecord {
            fifo_priority: self.fifo_priority,
            ..StallRecord::default()
        };
        for (cpu, thread) in self.threads {
            record.cpus.push(cpu);
            if let Ok(watched) = thread.join() {
                record.wake_ups += watched.wake_ups;
                record.stalls.extend(watched.stalls);
            }
        }
        record.stalls.sort_by_key(|s| s.due_ns);
        record
    }
}

/// One CPU's wake-ups until `stop`.
fn watch(cpu: usize, stop: &AtomicBool) -> CpuWatch {
    let mut watched = CpuWatch::default();
    let mut due = monotonic_ns() + PROBE_PERIOD_NS;
    while !stop.load(Ordering::Relaxed) {
        sleep_until_ns(due);
        let woke = monotonic_ns();
        watched.wake_ups += 1;
        if woke.saturating_sub(due) > STALL_THRESHOLD_NS {
            watched.stalls.push(Stall {
                cpu,
                due_ns: due,
                woke_ns: woke,
            });
        }
        // After a stall the next wake-up is a period on, not a burst through the missed ones.
        due = (due + PROBE_PERIOD_NS).max(woke + PROBE_PERIOD_NS / 2);
    }
    watched
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stall_overlaps_an_interval_it_shares_a_moment_with_and_no_other() {
        let stall = Stall {
            cpu: 0,
            due_ns: 100,
            woke_ns: 200,
        };
        assert_eq!(stall.late_ns(), 100);
        assert!(stall.overlaps(150, 300));
        assert!(stall.overlaps(0, 100));
        assert!(stall.overlaps(200, 250));
        assert!(stall.overlaps(120, 180));
        assert!(!stall.overlaps(0, 99));
        assert!(!stall.overlaps(201, 400));
    }

    #[test]
    fn the_probe_counts_its_wake_ups_on_every_cpu_it_watches() {
        let plan = RealtimePlan::off("a unit test");
        let probe = StallProbe::start(&plan).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(50));
        let record = probe.stop();
        assert_eq!(record.cpus, suspd::runtime::realtime::allowed_cpus());
        assert_eq!(record.fifo_priority, None);
        // 50 ms at 1 ms a CPU, less whatever the host took.
        assert!(
            record.wake_ups >= 10 * record.cpus.len() as u64,
            "{record:?}"
        );
        assert!(record.stalls.windows(2).all(|w| w[0].due_ns <= w[1].due_ns));
    }
}
