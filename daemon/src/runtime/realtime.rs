//! Real-time options for the control thread. Each one that the system does not permit is
//! skipped with a warning, so the daemon still runs (with worse timing) on a desktop.

use crate::config::RealtimeSection;

fn os_error() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Applies the options to the calling thread; returns the warnings.
pub fn apply(options: &RealtimeSection) -> Vec<String> {
    let mut warnings = Vec::new();
    // SAFETY (all blocks): plain syscalls on the calling thread with valid arguments.
    if options.timer_slack_ns > 0
        && unsafe {
            libc::prctl(
                libc::PR_SET_TIMERSLACK,
                options.timer_slack_ns as libc::c_ulong,
                0,
                0,
                0,
            )
        } != 0
    {
        warnings.push(format!(
            "timer slack {} ns not set: {}",
            options.timer_slack_ns,
            os_error()
        ));
    }
    if options.lock_memory && unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        warnings.push(format!(
            "mlockall failed: {} (needs CAP_IPC_LOCK or a higher RLIMIT_MEMLOCK)",
            os_error()
        ));
    }
    if let Some(cpu) = options.cpu {
        let ok = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
        };
        if !ok {
            warnings.push(format!("CPU affinity {cpu} not set: {}", os_error()));
        }
    }
    if options.priority > 0 {
        let param = libc::sched_param {
            sched_priority: i32::from(options.priority),
        };
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            warnings.push(format!(
                "SCHED_FIFO priority {} not set: {} (needs CAP_SYS_NICE or rtprio)",
                options.priority,
                os_error()
            ));
        }
    }
    warnings
}
