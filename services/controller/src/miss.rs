//! The deadline-miss policy as a pure state machine. The realtime loop measures whether each
//! cycle finished before its deadline and feeds that verdict to [`MissTracker::observe`],
//! which says what to do: nothing, degrade the gains, request the safe stop, or recover. No
//! clock and no I/O here, so every transition is unit-tested without a realtime run.

pub use shared::settings::{MissAction, MissPolicy};

/// Gain scale of the degraded mode.
pub const DEGRADED_GAIN_SCALE: f64 = 0.5;
/// On-time cycles in a row before the degraded mode returns to full gains.
pub const RECOVERY_CYCLES: u32 = 1000;

/// What the loop must do after a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissStep {
    /// Nothing changes.
    Hold,
    /// Enter the degraded mode: scale the 4ch gains by [`DEGRADED_GAIN_SCALE`].
    Degrade,
    /// Request the safe stop; `run` misses in a row so far. Returned on every late cycle while
    /// the run lasts (the controller latches the stop once).
    SafeStop {
        /// Consecutive misses including this cycle.
        run: u32,
    },
    /// Leave the degraded mode: full gains again.
    Recover,
}

/// The policy's state: the current runs of late and on-time cycles, and the mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MissTracker {
    policy: MissPolicy,
    late_run: u32,
    on_time_run: u32,
    degraded: bool,
}

impl MissTracker {
    /// A tracker at full gains, with no cycle seen yet.
    pub const fn new(policy: MissPolicy) -> Self {
        Self {
            policy,
            late_run: 0,
            on_time_run: 0,
            degraded: false,
        }
    }

    /// Takes one cycle's verdict (`late`: it finished after its deadline) and says what to do.
    #[inline]
    pub fn observe(&mut self, late: bool) -> MissStep {
        if late {
            self.late_run = self.late_run.saturating_add(1);
            self.on_time_run = 0;
        } else {
            self.late_run = 0;
            self.on_time_run = self.on_time_run.saturating_add(1);
        }
        if self.late_run >= self.policy.run_limit.max(1) {
            match self.policy.action {
                MissAction::Count => {}
                MissAction::Degrade if !self.degraded => {
                    self.degraded = true;
                    return MissStep::Degrade;
                }
                MissAction::Degrade => {}
                MissAction::SafeStop => {
                    return MissStep::SafeStop { run: self.late_run };
                }
            }
        }
        if self.degraded && self.on_time_run >= RECOVERY_CYCLES {
            self.degraded = false;
            return MissStep::Recover;
        }
        MissStep::Hold
    }

    /// Takes a late cycle followed by `skipped` periods that never ran (the loop overran
    /// them: a stall, a SIGSTOP, a preemption), each a missed deadline, and says what to do
    /// about all of them: the strongest step any of them calls for, so one long stall fires
    /// the policy as the same number of late cycles would.
    #[inline]
    pub fn observe_stall(&mut self, late: bool, skipped: u64) -> MissStep {
        let mut strongest = self.observe(late);
        for _ in 0..skipped {
            let step = self.observe(true);
            if strongest == MissStep::Hold || matches!(step, MissStep::SafeStop { .. }) {
                strongest = step;
            }
        }
        strongest
    }

    /// In the degraded mode.
    pub const fn degraded(&self) -> bool {
        self.degraded
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tracker(action: MissAction, run_limit: u32) -> MissTracker {
        MissTracker::new(MissPolicy { action, run_limit })
    }

    fn feed(t: &mut MissTracker, late: bool, n: u32) -> Vec<MissStep> {
        (0..n).map(|_| t.observe(late)).collect()
    }

    #[test]
    fn one_long_stall_fires_the_policy_as_its_missed_periods_would() {
        // A 247 ms SIGSTOP: one late cycle and 246 periods that never ran.
        let mut t = tracker(MissAction::SafeStop, 50);
        assert!(matches!(t.observe_stall(true, 246), MissStep::SafeStop { run } if run >= 50));
        let mut t = tracker(MissAction::Degrade, 50);
        assert_eq!(t.observe_stall(true, 246), MissStep::Degrade);
        assert!(t.degraded());
        // A short one stays below the limit.
        let mut t = tracker(MissAction::SafeStop, 50);
        assert_eq!(t.observe_stall(true, 10), MissStep::Hold);
        // Without skipped periods it is `observe`.
        let mut t = tracker(MissAction::SafeStop, 1);
        assert!(matches!(
            t.observe_stall(true, 0),
            MissStep::SafeStop { run: 1 }
        ));
    }

    #[test]
    fn count_never_acts() {
        let mut t = tracker(MissAction::Count, 3);
        assert!(feed(&mut t, true, 100).iter().all(|s| *s == MissStep::Hold));
        assert!(!t.degraded());
    }

    #[test]
    fn degrade_acts_once_at_the_run_limit_and_recovers_after_enough_on_time_cycles() {
        let mut t = tracker(MissAction::Degrade, 3);
        assert_eq!(feed(&mut t, true, 2), [MissStep::Hold; 2]);
        assert_eq!(t.observe(true), MissStep::Degrade);
        assert!(t.degraded());
        // Staying late does not degrade again.
        assert!(feed(&mut t, true, 10).iter().all(|s| *s == MissStep::Hold));
        // One cycle short of recovery, then a miss: the on-time run starts over.
        assert!(feed(&mut t, false, RECOVERY_CYCLES - 1)
            .iter()
            .all(|s| *s == MissStep::Hold));
        assert_eq!(t.observe(true), MissStep::Hold);
        assert!(t.degraded());
        assert!(feed(&mut t, false, RECOVERY_CYCLES - 1)
            .iter()
            .all(|s| *s == MissStep::Hold));
        assert_eq!(t.observe(false), MissStep::Recover);
        assert!(!t.degraded());
        // A new run degrades again.
        assert_eq!(feed(&mut t, true, 3)[2], MissStep::Degrade);
    }

    #[test]
    fn an_on_time_cycle_ends_the_run() {
        let mut t = tracker(MissAction::SafeStop, 3);
        feed(&mut t, true, 2);
        assert_eq!(t.observe(false), MissStep::Hold);
        assert_eq!(feed(&mut t, true, 2), [MissStep::Hold; 2]);
        assert_eq!(t.observe(true), MissStep::SafeStop { run: 3 });
    }

    #[test]
    fn safe_stop_is_requested_on_every_late_cycle_of_the_run() {
        let mut t = tracker(MissAction::SafeStop, 2);
        assert_eq!(
            feed(&mut t, true, 4),
            [
                MissStep::Hold,
                MissStep::SafeStop { run: 2 },
                MissStep::SafeStop { run: 3 },
                MissStep::SafeStop { run: 4 }
            ]
        );
        assert!(!t.degraded());
    }

    #[test]
    fn a_zero_run_limit_acts_on_the_first_miss_only() {
        let mut t = tracker(MissAction::SafeStop, 0);
        assert_eq!(t.observe(false), MissStep::Hold);
        assert_eq!(t.observe(true), MissStep::SafeStop { run: 1 });
    }
}
