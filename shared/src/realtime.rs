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

/// Which side of the lockstep pair a process is (see [`pin_lockstep`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LockstepSide {
    /// The controller: the first core the process may use.
    Controller,
    /// The hardware process (the simulator): the second.
    Hardware,
    /// Inference (autonomous runs): the controller's core. The controller waits for it on
    /// every model cycle and it waits for the controller in between, so they take turns on
    /// one core (both yield it while they wait) instead of a third spinning process taking
    /// slices from whichever of the pair it lands beside.
    Inference,
}

/// Lockstep: keeps the calling process on a core of its own beside its partner. The hardware
/// process and the controller poll for each other, a microsecond a handoff while each has a
/// core; once the scheduler puts both on one core (after a third process woke there), each
/// handoff waits out the other's spin before it yields, ≈ 100 µs, cycle after cycle, and the
/// kernel leaves two busy, cache-hot tasks together for tens of milliseconds. Measured on
/// this 2-core VM: runs of 80 and more such cycles in a 3 s drawing trial.
///
/// `configured` (the process's `--lockstep-cpu`, which the supervisor names from
/// [`lockstep_cores`] for each job of a set, else its `cpu` setting) wins; otherwise the controller (and inference)
/// take the first core of the process's allowed set and the hardware the second. `Ok(None)`
/// when there is nothing to separate (one core allowed); `Ok(Some(core))` is where the
/// process now runs.
pub fn pin_lockstep(
    side: LockstepSide,
    configured: Option<usize>,
) -> Result<Option<usize>, String> {
    let cpu = match configured {
        Some(cpu) => cpu,
        None => match lockstep_cores(0)? {
            None => return Ok(None),
            Some((controller, hardware)) => match side {
                LockstepSide::Controller | LockstepSide::Inference => controller,
                LockstepSide::Hardware => hardware,
            },
        },
    };
    let mut set = nix::sched::CpuSet::new();
    set.set(cpu)
        .and_then(|_| nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set))
        .map_err(|e| {
            format!("keeping to core {cpu} refused ({e}): check the core exists and is in the cgroup's cpuset")
        })?;
    Ok(Some(cpu))
}

/// The (controller, hardware) cores of lockstep job `job` among the calling process's allowed
/// cores: job 0 the first two, job 1 the next two, and so on around (jobs beyond half the
/// cores share pairs). `None` with a single core.
pub fn lockstep_cores(job: usize) -> Result<Option<(usize, usize)>, String> {
    let allowed = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0))
        .map_err(|e| format!("reading the allowed cores ({e})"))?;
    let cores: Vec<usize> = (0..nix::sched::CpuSet::count())
        .filter(|&c| allowed.is_set(c).unwrap_or(false))
        .collect();
    let n = cores.len();
    if n < 2 {
        return Ok(None);
    }
    let pair = job % (n / 2);
    Ok(Some((cores[2 * pair], cores[2 * pair + 1])))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn allowed() -> Vec<usize> {
        let set = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)).unwrap();
        (0..nix::sched::CpuSet::count())
            .filter(|&c| set.is_set(c).unwrap())
            .collect()
    }

    /// Runs `f` on a thread of its own (affinity is per thread), so the test runner's threads
    /// keep theirs.
    fn on_own_thread<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
        std::thread::spawn(f).join().unwrap()
    }

    #[test]
    fn the_lockstep_pair_keeps_to_two_different_cores_and_inference_to_the_controllers() {
        let cores = allowed();
        let pin = |side| {
            on_own_thread(move || {
                let got = pin_lockstep(side, None).unwrap();
                let now = allowed();
                (got, now)
            })
        };
        let (controller, c_now) = pin(LockstepSide::Controller);
        let (hardware, h_now) = pin(LockstepSide::Hardware);
        let (inference, _) = pin(LockstepSide::Inference);
        if cores.len() < 2 {
            assert_eq!((controller, hardware), (None, None));
            return;
        }
        let (c, h) = (controller.unwrap(), hardware.unwrap());
        assert_ne!(c, h, "the pair must not share a core");
        assert_eq!(inference, Some(c));
        // The kernel really keeps each thread there.
        assert_eq!((c_now, h_now), (vec![c], vec![h]));
    }

    #[test]
    fn a_configured_core_wins_and_jobs_get_pairs_of_their_own() {
        let cores = allowed();
        let first = cores[0];
        let (got, now) = on_own_thread(move || {
            let got = pin_lockstep(LockstepSide::Hardware, Some(first)).unwrap();
            (got, allowed())
        });
        assert_eq!((got, now), (Some(first), vec![first]));
        let pairs: Vec<_> = (0..cores.len())
            .map(|j| lockstep_cores(j).unwrap())
            .collect();
        if cores.len() < 2 {
            assert!(pairs.iter().all(Option::is_none));
            return;
        }
        for (j, pair) in pairs.iter().enumerate() {
            let (c, h) = pair.unwrap();
            assert_ne!(c, h);
            if j < cores.len() / 2 {
                // Every pair before the cores run out is disjoint from the others.
                for other in &pairs[..j] {
                    let (oc, oh) = other.unwrap();
                    assert!(![oc, oh].contains(&c) && ![oc, oh].contains(&h));
                }
            }
        }
        // Beyond half the cores, pairs are shared around.
        assert_eq!(pairs[cores.len() / 2], pairs[0]);
    }

    #[test]
    fn a_core_outside_the_allowed_set_is_refused_with_its_number() {
        let cores = allowed();
        let outside = (0..nix::sched::CpuSet::count())
            .find(|c| !cores.contains(c))
            .unwrap();
        let err = on_own_thread(move || pin_lockstep(LockstepSide::Controller, Some(outside)))
            .unwrap_err();
        assert!(err.contains(&format!("core {outside}")), "{err}");
    }
}
