//! Real-time options for the control thread. Each one that the system does not permit is
//! skipped with a warning, so the daemon still runs (with worse timing) on a desktop.

use nix::sched::{sched_getaffinity, CpuSet};
use nix::sys::mman::{mlockall, MlockAllFlags};
use nix::unistd::Pid;

use crate::config::RealtimePlan;

/// The CPUs this process may run on (its affinity mask), lowest first.
pub fn allowed_cpus() -> Vec<usize> {
    match sched_getaffinity(Pid::from_raw(0)) {
        Ok(set) => (0..CpuSet::count())
            .filter(|&cpu| set.is_set(cpu).unwrap_or(false))
            .collect(),
        Err(_) => Vec::new(),
    }
}

pub use canbus::rt::set_fifo_priority;

/// Pins the calling thread to the plan's CPU, if it names one: called before the daemon
/// starts its other threads, so they inherit the mask. Returns the warning, if refused.
pub fn pin(plan: &RealtimePlan) -> Option<String> {
    let cpu = plan.cpu?;
    canbus::rt::pin_to_cpu(cpu)
        .err()
        .map(|e| format!("CPU affinity {cpu} not set: {e}"))
}

/// What applying the plan got.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Applied {
    /// One line for each option refused.
    pub warnings: Vec<String>,
    /// The SCHED_FIFO priority the thread now runs at, when one was asked for and granted.
    pub fifo_priority: Option<u8>,
}

/// Applies the rest of the plan to the calling thread.
pub fn apply(plan: &RealtimePlan) -> Applied {
    let mut warnings = Vec::new();
    if plan.timer_slack_ns > 0 {
        if let Err(e) = nix::sys::prctl::set_timerslack(plan.timer_slack_ns as libc::c_ulong) {
            warnings.push(format!(
                "timer slack {} ns not set: {}",
                plan.timer_slack_ns,
                e.desc()
            ));
        }
    }
    if plan.lock_memory {
        if let Err(e) = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
            warnings.push(format!(
                "mlockall failed: {} (needs CAP_IPC_LOCK or a higher RLIMIT_MEMLOCK)",
                e.desc()
            ));
        }
    }
    let fifo_priority = plan
        .fifo_priority
        .and_then(|priority| match set_fifo_priority(priority) {
            Ok(()) => Some(priority),
            Err(e) => {
                warnings.push(format!(
                    "SCHED_FIFO priority {priority} not set: {e} (needs CAP_SYS_NICE or rtprio)"
                ));
                None
            }
        });
    Applied {
        warnings,
        fifo_priority,
    }
}
