//! Real-time scheduling of the calling thread (I/O: system calls; call once at start of
//! the real-time thread, never in the cycle): SCHED_FIFO, memory locking, CPU affinity.

use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy, ThreadPriority,
    ThreadPriorityValue, ThreadSchedulePolicy,
};

/// What was asked for and what was granted; the daemon reports it once at start.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SchedReport {
    /// SCHED_FIFO at the priority was granted.
    pub fifo: bool,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded.
    pub memory_locked: bool,
    /// Affinity set to the requested CPUs.
    pub affinity: bool,
    /// One line per refusal, with the OS error and the fix.
    pub refusals: Vec<String>,
}

/// Apply SCHED_FIFO `priority` (1..=99), lock memory and pin to `cpus` (empty: leave as is).
pub fn make_current_thread_realtime(priority: u8, cpus: &[usize]) -> SchedReport {
    let mut r = SchedReport::default();
    let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
    let prio =
        ThreadPriorityValue::try_from(priority.clamp(1, 99)).map(ThreadPriority::Crossplatform);
    match prio.map(|p| set_thread_priority_and_policy(thread_native_id(), p, policy)) {
        Ok(Ok(())) => r.fifo = true,
        Ok(Err(e)) => r.refusals.push(format!(
            "SCHED_FIFO priority {priority} refused ({e:?}): run as root, grant CAP_SYS_NICE, or raise LimitRTPRIO"
        )),
        Err(e) => r.refusals.push(format!("priority {priority} invalid: {e}")),
    }
    // SAFETY: plain system call with constant flags.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        r.memory_locked = true;
    } else {
        r.refusals.push(format!(
            "mlockall refused ({}): grant CAP_IPC_LOCK or raise LimitMEMLOCK; page faults may delay cycles",
            std::io::Error::last_os_error()
        ));
    }
    if !cpus.is_empty() {
        // SAFETY: `set` is a zeroed cpu_set_t; CPU_SET only writes inside it.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for &c in cpus {
                libc::CPU_SET(c, &mut set);
            }
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
                r.affinity = true;
            } else {
                r.refusals.push(format!(
                    "CPU affinity {cpus:?} refused ({})",
                    std::io::Error::last_os_error()
                ));
            }
        }
    }
    r
}

impl SchedReport {
    /// Everything asked for was granted: SCHED_FIFO, locked memory, and the affinity when
    /// CPUs were given (what `[daemon] require-realtime = true` requires).
    pub fn all_granted(&self, cpus: &[usize]) -> bool {
        self.fifo && self.memory_locked && (cpus.is_empty() || self.affinity)
    }
}
