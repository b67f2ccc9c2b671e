//! Real-time scheduling for the threads at either end of a bus: SCHED_FIFO for the calling
//! thread, and hot-path threads started with an explicit stack size at a priority.

/// Puts the calling thread at SCHED_FIFO `priority` (1..=99).
#[cfg(target_os = "linux")]
pub fn set_fifo_priority(priority: u8) -> std::io::Result<()> {
    // Neither std nor nix offers sched_setscheduler; the call is made directly.
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: pid 0 is the calling thread, and `param` is a live, initialised sched_param
    // that the kernel only reads.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// SCHED_FIFO is Linux's; elsewhere the request is refused.
#[cfg(not(target_os = "linux"))]
pub fn set_fifo_priority(_priority: u8) -> std::io::Result<()> {
    Err(std::io::Error::new(
        std::io::ErrorKind::Unsupported,
        "SCHED_FIFO needs Linux",
    ))
}

/// Pins the calling thread (and the threads it starts afterwards, which inherit the mask)
/// to `cpu`.
#[cfg(target_os = "linux")]
pub fn pin_to_cpu(cpu: usize) -> std::io::Result<()> {
    use nix::sched::{sched_setaffinity, CpuSet};
    let mut set = CpuSet::new();
    set.set(cpu)
        .and_then(|()| sched_setaffinity(nix::unistd::Pid::from_raw(0), &set))
        .map_err(std::io::Error::from)
}

/// CPU affinity is Linux's here; elsewhere the request is refused.
#[cfg(not(target_os = "linux"))]
pub fn pin_to_cpu(_cpu: usize) -> std::io::Result<()> {
    Err(std::io::Error::new(
        std::io::ErrorKind::Unsupported,
        "CPU affinity needs Linux",
    ))
}

/// Whether this process may use SCHED_FIFO: tried on a short-lived thread, so the caller's
/// own scheduling is untouched. The error says why not.
pub fn fifo_permitted() -> std::io::Result<()> {
    std::thread::Builder::new()
        .name("rt-probe".into())
        .stack_size(64 * 1024)
        .spawn(|| set_fifo_priority(1))?
        .join()
        .unwrap_or_else(|_| Err(std::io::Error::other("probe thread panicked")))
}

/// Starts a thread with a stack of `stack_bytes` (so locked memory holds what the thread
/// needs, not the 2 MiB default) that moves itself to SCHED_FIFO `priority` first, when one
/// is given. `on_refused` hears why the priority could not be set; the thread runs anyway.
pub fn spawn_hot<T: Send + 'static>(
    name: &str,
    stack_bytes: usize,
    priority: Option<u8>,
    on_refused: impl FnOnce(std::io::Error) + Send + 'static,
    body: impl FnOnce() -> T + Send + 'static,
) -> std::io::Result<std::thread::JoinHandle<T>> {
    std::thread::Builder::new()
        .name(name.into())
        .stack_size(stack_bytes)
        .spawn(move || {
            if let Some(p) = priority {
                if let Err(e) = set_fifo_priority(p) {
                    on_refused(e);
                }
            }
            body()
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn priority_zero_and_past_99_are_refused() {
        // 0 is not a SCHED_FIFO priority, 100 is past the range: EINVAL whatever the rights.
        for p in [0u8, 100] {
            let e = std::thread::spawn(move || set_fifo_priority(p))
                .join()
                .expect("thread ran")
                .expect_err("out of range");
            assert_eq!(e.raw_os_error(), Some(libc::EINVAL), "priority {p}: {e}");
        }
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_thread_pinned_to_a_cpu_it_may_use_runs_there_only() {
        let allowed = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)).expect("mask");
        let cpu = (0..nix::sched::CpuSet::count())
            .find(|c| allowed.is_set(*c).unwrap_or(false))
            .expect("some CPU");
        let mask = std::thread::spawn(move || {
            pin_to_cpu(cpu).expect("pinned");
            nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)).expect("mask")
        })
        .join()
        .expect("joined");
        let set: Vec<usize> = (0..nix::sched::CpuSet::count())
            .filter(|c| mask.is_set(*c).unwrap_or(false))
            .collect();
        assert_eq!(set, [cpu]);
    }

    #[test]
    fn a_hot_thread_runs_its_body_whether_or_not_the_priority_is_granted() {
        let handle = spawn_hot("hot", 128 * 1024, Some(5), |_| {}, || 6 * 7).expect("spawned");
        assert_eq!(handle.join().expect("joined"), 42);
    }
}
