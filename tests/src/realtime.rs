//! The bench's real-time plan: which SCHED_FIFO priorities the processes on the hot path
//! run at, and on which CPU. By default every hot thread runs at SCHED_FIFO where the
//! machine permits it (root, CAP_SYS_NICE or an rtprio limit), with memory locked, and the
//! controller and the car share one CPU (the last this process may use): on a virtual
//! machine a vCPU the host holds back then stalls both together, a late car and a waiting
//! controller never seeing each other across two vCPUs. `--no-rt` turns it all off.

use serde::{Deserialize, Serialize};

/// The emulator's cycle thread: the car is hardware, so on a shared CPU its set goes out
/// before the controller's cycle that wants it, and a stall that holds both back lets the
/// car catch up first.
pub const EMULATOR_PRIORITY: u8 = 80;
/// suspd's control thread, its receive thread one above (the echo peer in its place,
/// cyclictest beside it): below the car, above all ordinary work.
pub const SUSPD_PRIORITY: u8 = 70;

/// What a bench run asks of the scheduler.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RealtimePlan {
    /// SCHED_FIFO priority of suspd's hot threads (and of the echo peer's in its place).
    pub suspd_priority: Option<u8>,
    /// SCHED_FIFO priority of the emulator's cycle thread.
    pub emulator_priority: Option<u8>,
    /// suspd locks its memory.
    pub lock_memory: bool,
    /// The CPU every process on the hot path is pinned to.
    pub cpu: Option<usize>,
    /// One line saying what was chosen and why.
    pub note: String,
}

impl RealtimePlan {
    /// The default scheduler for everything.
    pub fn off(why: &str) -> Self {
        Self {
            suspd_priority: None,
            emulator_priority: None,
            lock_memory: false,
            cpu: None,
            note: format!("real-time priority off ({why})"),
        }
    }

    /// Real-time priority if this process may use SCHED_FIFO (the children inherit its
    /// rights), else [`Self::off`] with the reason.
    pub fn where_permitted() -> Self {
        let cpu = suspd::runtime::realtime::allowed_cpus().last().copied();
        match canbus::rt::fifo_permitted() {
            Ok(()) => Self {
                suspd_priority: Some(SUSPD_PRIORITY),
                emulator_priority: Some(EMULATOR_PRIORITY),
                lock_memory: true,
                cpu,
                note: format!(
                    "real time: SCHED_FIFO {EMULATOR_PRIORITY} for the emulator's cycle thread, {SUSPD_PRIORITY} for suspd's control thread (its receive thread one above), memory locked, both on CPU {} (--no-rt turns it off)",
                    cpu.map_or_else(|| "any".to_string(), |c| c.to_string())
                ),
            },
            Err(e) => Self::off(&format!(
                "SCHED_FIFO not permitted here: {e}; run as root or grant CAP_SYS_NICE"
            )),
        }
    }

    /// `--cpu N`, when the plan pins.
    fn cpu_args(&self) -> Vec<String> {
        self.cpu
            .map(|c| vec!["--cpu".to_string(), c.to_string()])
            .unwrap_or_default()
    }

    /// `suspd`'s flags for this plan.
    pub fn suspd_args(&self) -> Vec<String> {
        match self.suspd_priority {
            Some(p) => {
                let mut args = vec!["--priority".to_string(), p.to_string()];
                if self.lock_memory {
                    args.push("--lock-memory".into());
                }
                args.extend(self.cpu_args());
                args
            }
            None => vec!["--no-rt".into()],
        }
    }

    /// The echo peer's flags: suspd's priority and CPU, in suspd's place.
    pub fn echo_args(&self) -> Vec<String> {
        let mut args = self
            .suspd_priority
            .map(|p| vec!["--priority".to_string(), p.to_string()])
            .unwrap_or_default();
        args.extend(self.cpu_args());
        args
    }

    /// `plant-emulator run`'s flags for this plan.
    pub fn emulator_args(&self) -> Vec<String> {
        let mut args = self
            .emulator_priority
            .map(|p| vec!["--priority".to_string(), p.to_string()])
            .unwrap_or_default();
        args.extend(self.cpu_args());
        args
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_passes_no_rt_and_no_priority() {
        let plan = RealtimePlan::off("asked");
        assert_eq!(plan.suspd_args(), ["--no-rt"]);
        assert!(plan.emulator_args().is_empty());
        assert!(plan.note.contains("asked"));
    }

    #[test]
    fn the_permitted_plan_matches_what_the_machine_allows() {
        let plan = RealtimePlan::where_permitted();
        let permitted = canbus::rt::fifo_permitted().is_ok();
        assert_eq!(plan.suspd_priority.is_some(), permitted, "{}", plan.note);
        if permitted {
            let cpu = plan.cpu.expect("a CPU to pin to").to_string();
            assert_eq!(
                plan.suspd_args(),
                ["--priority", "70", "--lock-memory", "--cpu", &cpu].map(String::from)
            );
            assert_eq!(
                plan.emulator_args(),
                ["--priority", "80", "--cpu", &cpu].map(String::from)
            );
            assert_eq!(
                plan.echo_args(),
                ["--priority", "70", "--cpu", &cpu].map(String::from)
            );
        }
    }
}
