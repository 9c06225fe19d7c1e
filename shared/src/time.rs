//! Time as `u64` nanoseconds of CLOCK_MONOTONIC, absolute sleeps, and the bounded busy-wait
//! used by lockstep processes.

use std::time::{Duration, Instant};

/// Now on CLOCK_MONOTONIC, ns.
#[inline]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (clock_nanosleep, TIMER_ABSTIME), so
/// periods do not drift by the loop's own run time. Retries on EINTR.
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// Polls `poll` until it yields a value or CLOCK_MONOTONIC reaches `until_ns` (then `None`):
/// a pause hint between polls and a `sched_yield` every 256th, so a peer that shares the core
/// (unpinned, or a same-priority FIFO task) still gets to run. The realtime hardware's wait for
/// a command it knows is due soon.
#[inline]
pub fn spin_until<T>(until_ns: u64, mut poll: impl FnMut() -> Option<T>) -> Option<T> {
    let mut step = 0u32;
    loop {
        if let Some(v) = poll() {
            return Some(v);
        }
        if monotonic_ns() >= until_ns {
            return None;
        }
        step = step.wrapping_add(1);
        if step.is_multiple_of(256) {
            std::thread::yield_now();
        } else {
            std::hint::spin_loop();
        }
    }
}

/// How a lockstep process waits for its peer's next message: spin first (a round trip costs
/// ≈ 2 µs this way, against ≈ 40 µs per event wake-up on a 2-vCPU VM), then yield so a third
/// process (the recorder) can run, then sleep briefly so an idle wait does not burn a core.
#[derive(Debug, Clone, Copy)]
pub struct Backoff {
    spins: u32,
    started: Option<Instant>,
}

/// Pure spins before yielding.
const SPIN_LIMIT: u32 = 2_000;
/// After this long without a message, sleep between polls.
const YIELD_PHASE: Duration = Duration::from_micros(500);
/// Sleep between polls in the last phase.
const SLEEP_STEP: Duration = Duration::from_micros(50);

impl Default for Backoff {
    fn default() -> Self {
        Self::new()
    }
}

impl Backoff {
    /// A fresh wait.
    pub const fn new() -> Self {
        Self {
            spins: 0,
            started: None,
        }
    }

    /// Polls `poll` until it yields a value or `timeout` passes (then `None`).
    #[inline]
    pub fn wait_for<T>(timeout: Duration, mut poll: impl FnMut() -> Option<T>) -> Option<T> {
        let mut b = Self::new();
        loop {
            if let Some(v) = poll() {
                return Some(v);
            }
            if b.snooze() > timeout {
                return poll();
            }
        }
    }

    /// Waits a little; returns how long this wait has lasted so far.
    #[inline]
    pub fn snooze(&mut self) -> Duration {
        if self.spins < SPIN_LIMIT {
            self.spins += 1;
            std::hint::spin_loop();
            if !self.spins.is_multiple_of(256) {
                return Duration::ZERO;
            }
        }
        let started = *self.started.get_or_insert_with(Instant::now);
        let waited = started.elapsed();
        if waited < YIELD_PHASE {
            std::thread::yield_now();
        } else {
            std::thread::sleep(SLEEP_STEP);
        }
        waited
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absolute_sleep_never_wakes_early() {
        let t0 = monotonic_ns();
        let deadline = t0 + 2_000_000;
        sleep_until_ns(deadline);
        assert!(monotonic_ns() >= deadline);
    }

    #[test]
    fn backoff_gives_up_after_the_timeout() {
        let got: Option<()> = Backoff::wait_for(Duration::from_millis(5), || None);
        assert!(got.is_none());
        let mut n = 0;
        let got = Backoff::wait_for(Duration::from_secs(1), || {
            n += 1;
            (n > 10).then_some(n)
        });
        assert_eq!(got, Some(11));
    }

    #[test]
    fn a_bounded_spin_ends_at_its_deadline_or_on_a_value() {
        let deadline = monotonic_ns() + 1_000_000;
        let got: Option<()> = spin_until(deadline, || None);
        assert!(got.is_none() && monotonic_ns() >= deadline);
        let mut n = 0;
        let got = spin_until(monotonic_ns() + 1_000_000_000, || {
            n += 1;
            (n > 300).then_some(n)
        });
        assert_eq!(got, Some(301));
        // A deadline already passed still polls once.
        assert_eq!(spin_until(0, || Some(7)), Some(7));
    }
}
