//! Realtime set-up of a process: locked memory, SCHED_FIFO, CPU affinity, timer slack.
//! Where the system refuses (no CAP_SYS_NICE, RLIMIT_RTPRIO = 0, a container), the process
//! runs anyway and says once, clearly, which guarantee it lacks and how to grant it.

use serde::{Deserialize, Serialize};

/// What a process asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RealtimeRequest {
    /// SCHED_FIFO priority 1..=99; `None` keeps the default scheduler.
    pub fifo_priority: Option<i32>,
    /// CPU to pin to; `None` leaves affinity alone.
    pub cpu: Option<usize>,
    /// Lock all current and future pages (no page faults in the loop).
    pub lock_memory: bool,
}

/// What the process got; each `Err` says what is missing and how to grant it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RealtimeReport {
    /// mlockall(MCL_CURRENT | MCL_FUTURE).
    pub memory_locked: Result<(), String>,
    /// sched_setscheduler(SCHED_FIFO).
    pub fifo: Result<(), String>,
    /// sched_setaffinity.
    pub affinity: Result<(), String>,
    /// prctl(PR_SET_TIMERSLACK, 1 ns).
    pub timer_slack: Result<(), String>,
}

impl RealtimeReport {
    /// The guarantees that are missing, one line each.
    pub fn missing(&self) -> Vec<String> {
        [
            &self.memory_locked,
            &self.fifo,
            &self.affinity,
            &self.timer_slack,
        ]
        .iter()
        .filter_map(|r| r.as_ref().err().cloned())
        .collect()
    }

    /// Logs each missing guarantee once, as a warning (set-up only; it allocates).
    pub fn warn_missing(&self) {
        for missing in self.missing() {
            tracing::warn!("realtime guarantee missing: {missing}");
        }
    }
}

/// Applies `req` to the calling process (all threads created afterwards inherit it).
pub fn apply(req: &RealtimeRequest) -> RealtimeReport {
    let memory_locked = if req.lock_memory {
        // SAFETY: mlockall has no memory-safety preconditions.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            Ok(())
        } else {
            Err(format!(
                "memory not locked ({}): page faults may stall the loop; raise RLIMIT_MEMLOCK (LimitMEMLOCK=infinity in the unit, or `ulimit -l unlimited`)",
                std::io::Error::last_os_error()
            ))
        }
    } else {
        Ok(())
    };
    let fifo = match req.fifo_priority {
        None => Ok(()),
        Some(prio) => {
            let param = libc::sched_param {
                sched_priority: prio,
            };
            // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
            let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
            if rc == 0 {
                Ok(())
            } else {
                Err(format!(
                    "SCHED_FIFO priority {prio} refused ({}): the loop competes with every other process; grant CAP_SYS_NICE or RLIMIT_RTPRIO ≥ {prio} (LimitRTPRIO={prio} in the unit, or /etc/security/limits.d)",
                    std::io::Error::last_os_error()
                ))
            }
        }
    };
    let affinity = match req.cpu {
        None => Ok(()),
        Some(cpu) => {
            let mut set = nix::sched::CpuSet::new();
            match set
                .set(cpu)
                .and_then(|_| nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set))
            {
                Ok(()) => Ok(()),
                Err(e) => Err(format!(
                    "CPU affinity to core {cpu} refused ({e}): the loop may migrate between cores; check the core exists and is in the cgroup's cpuset"
                )),
            }
        }
    };
    // SAFETY: PR_SET_TIMERSLACK takes an unsigned long value and no pointers.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
    let timer_slack = if rc == 0 {
        Ok(())
    } else {
        Err(format!(
            "timer slack not reduced ({}): wake-ups may be up to 50 µs late",
            std::io::Error::last_os_error()
        ))
    };
    RealtimeReport {
        memory_locked,
        fifo,
        affinity,
        timer_slack,
    }
}

/// Holds `/dev/cpu_dma_latency` at `max_us` for the rest of the process (the kernel keeps the
/// request while the file stays open). With 0, idle cores poll instead of entering deep C-states
/// — on a VM, instead of halting into the hypervisor — which is what makes `cyclictest`'s
/// wake-ups fast; the controller asks for the same. Costs power on idle cores.
pub fn hold_cpu_latency(max_us: i32) -> Result<(), String> {
    use std::io::Write;
    static HELD: std::sync::OnceLock<std::fs::File> = std::sync::OnceLock::new();
    if HELD.get().is_some() {
        return Ok(());
    }
    let path = "/dev/cpu_dma_latency";
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| {
            format!(
                "CPU wake-up latency not held at {max_us} µs ({path}: {e}): idle cores may sleep deeply and wake-ups take longer; run as root or give the group write access (a udev rule: KERNEL==\"cpu_dma_latency\", GROUP=\"bilateral\", MODE=\"0660\")"
            )
        })?;
    f.write_all(&max_us.to_ne_bytes())
        .map_err(|e| format!("writing {path}: {e}"))?;
    let _ = HELD.set(f);
    Ok(())
}
