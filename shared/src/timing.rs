//! Per-cycle timing of a periodic process: wake-up latency and compute time in preallocated
//! histograms, deadline misses counted with the worst ones kept — recording allocates nothing.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Largest value the histograms resolve, ns (longer cycles are clamped, and still counted as
/// misses with their true lateness).
const MAX_TRACKED_NS: u64 = 10_000_000_000;
/// How many of the worst misses are kept with their cycle numbers.
pub const WORST_KEPT: usize = 16;

/// One deadline miss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Miss {
    /// Cycle that overran.
    pub cycle: u64,
    /// Monotonic time the cycle was due, ns.
    pub due_ns: u64,
    /// How late the cycle finished after its deadline, ns.
    pub lateness_ns: u64,
}

/// Histograms and miss records of one process.
#[derive(Debug, Clone)]
pub struct CycleStats {
    wake_latency: Histogram<u64>,
    compute: Histogram<u64>,
    cycles: u64,
    misses: u64,
    worst: [Miss; WORST_KEPT],
    worst_len: usize,
    first_due_ns: Option<u64>,
    skipped: u64,
}

/// Percentiles of one histogram, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    pub p999_us: f64,
    /// Maximum, µs.
    pub max_us: f64,
}

/// One bucket of a log-spaced histogram: the count of values up to `upper_us` (and above the
/// previous bucket's bound).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Bucket {
    /// Upper bound, µs.
    pub upper_us: f64,
    /// Values in the bucket.
    pub count: u64,
}

/// What a process reports about its cycles at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TimingSummary {
    /// "controller", "inference", …
    pub process: String,
    /// Clock mode of the run.
    pub clock: String,
    /// Period, µs.
    pub period_us: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that finished after their deadline (one event each).
    pub deadline_misses: u64,
    /// Periods that never ran because a cycle overran them (a stall of 250 ms is one late
    /// cycle and ≈ 249 skipped periods); the deadline-miss policy counts them as misses.
    #[serde(default)]
    pub skipped_periods: u64,
    /// Wake-up latency: actual wake-up minus the due time.
    pub wake_latency: Percentiles,
    /// Compute time: wake-up to command sent.
    pub compute: Percentiles,
    /// The worst misses, latest first among equals.
    pub worst_misses: Vec<Miss>,
    /// Monotonic due time of the first cycle recorded, ns (turns a miss's `due_ns` into a
    /// time into the run).
    #[serde(default)]
    pub first_due_ns: u64,
    /// Wake-up latency distribution, buckets growing by 25 % from 1 µs (empty ones left out).
    #[serde(default)]
    pub wake_histogram: Vec<Bucket>,
    /// Compute time distribution, same buckets.
    #[serde(default)]
    pub compute_histogram: Vec<Bucket>,
}

impl Default for CycleStats {
    fn default() -> Self {
        Self::new()
    }
}

impl CycleStats {
    /// Empty statistics (allocates the histograms now, never later).
    pub fn new() -> Self {
        let h =
            || Histogram::new_with_bounds(1, MAX_TRACKED_NS, 3).expect("static bounds are valid");
        Self {
            wake_latency: h(),
            compute: h(),
            cycles: 0,
            misses: 0,
            worst: [Miss::default(); WORST_KEPT],
            worst_len: 0,
            first_due_ns: None,
            skipped: 0,
        }
    }

    /// Records one cycle. `deadline_ns` is when it had to be finished.
    #[inline]
    pub fn record(
        &mut self,
        cycle: u64,
        due_ns: u64,
        woke_ns: u64,
        done_ns: u64,
        deadline_ns: u64,
    ) {
        self.cycles += 1;
        if self.first_due_ns.is_none() {
            self.first_due_ns = Some(due_ns);
        }
        self.wake_latency
            .saturating_record(woke_ns.saturating_sub(due_ns).max(1));
        self.compute
            .saturating_record(done_ns.saturating_sub(woke_ns).max(1));
        if done_ns > deadline_ns {
            self.misses += 1;
            self.keep_worst(Miss {
                cycle,
                due_ns,
                lateness_ns: done_ns - deadline_ns,
            });
        }
    }

    /// Records `periods` ticks that never ran because the loop overran them (a stall): each
    /// is a deadline missed without a cycle of its own (`skipped_periods`).
    #[inline]
    pub fn record_skipped(&mut self, periods: u64) {
        self.skipped += periods;
    }

    /// Records a stall seen only on waking (a loop that takes the newest input, like
    /// inference's): the tick due at `due_ns` ran `lateness_ns` late — one miss, with its
    /// lateness among the worst — and `skipped` periods after it never ran.
    #[inline]
    pub fn record_stall(&mut self, cycle: u64, due_ns: u64, lateness_ns: u64, skipped: u64) {
        self.misses += 1;
        self.skipped += skipped;
        self.keep_worst(Miss {
            cycle,
            due_ns,
            lateness_ns,
        });
    }

    /// Records a compute time only (lockstep: there is no due time to be late for).
    #[inline]
    pub fn record_compute(&mut self, compute_ns: u64) {
        self.cycles += 1;
        self.compute.saturating_record(compute_ns.max(1));
    }

    /// Cycles recorded.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// Misses recorded.
    pub fn misses(&self) -> u64 {
        self.misses
    }

    fn keep_worst(&mut self, m: Miss) {
        if self.worst_len < WORST_KEPT {
            self.worst[self.worst_len] = m;
            self.worst_len += 1;
            return;
        }
        let (i, smallest) = self
            .worst
            .iter()
            .enumerate()
            .min_by_key(|(_, w)| w.lateness_ns)
            .map(|(i, w)| (i, *w))
            .expect("WORST_KEPT > 0");
        if m.lateness_ns >= smallest.lateness_ns {
            self.worst[i] = m;
        }
    }

    /// The end-of-run summary (allocates; call after the loop).
    pub fn summary(&self, process: &str, clock: &str, period_us: f64) -> TimingSummary {
        let p = |h: &Histogram<u64>| Percentiles {
            count: h.len(),
            p50_us: h.value_at_quantile(0.5) as f64 / 1e3,
            p99_us: h.value_at_quantile(0.99) as f64 / 1e3,
            p999_us: h.value_at_quantile(0.999) as f64 / 1e3,
            max_us: h.max() as f64 / 1e3,
        };
        let buckets = |h: &Histogram<u64>| -> Vec<Bucket> {
            if h.is_empty() {
                return Vec::new();
            }
            h.iter_log(1000, 1.25)
                .filter(|v| v.count_since_last_iteration() > 0)
                .map(|v| Bucket {
                    upper_us: v.value_iterated_to() as f64 / 1e3,
                    count: v.count_since_last_iteration(),
                })
                .collect()
        };
        let mut worst = self.worst[..self.worst_len].to_vec();
        worst.sort_by_key(|m| std::cmp::Reverse(m.lateness_ns));
        TimingSummary {
            process: process.to_string(),
            clock: clock.to_string(),
            period_us,
            cycles: self.cycles,
            deadline_misses: self.misses,
            skipped_periods: self.skipped,
            wake_latency: p(&self.wake_latency),
            compute: p(&self.compute),
            worst_misses: worst,
            first_due_ns: self.first_due_ns.unwrap_or(0),
            wake_histogram: buckets(&self.wake_latency),
            compute_histogram: buckets(&self.compute),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn misses_are_counted_with_their_lateness() {
        let mut s = CycleStats::new();
        for k in 0..100u64 {
            let due = k * 1_000_000;
            let done = if k % 10 == 0 {
                due + 1_300_000
            } else {
                due + 200_000
            };
            s.record(k, due, due + 50_000, done, due + 1_000_000);
        }
        let sum = s.summary("controller", "realtime", 1000.0);
        assert_eq!(sum.cycles, 100);
        assert_eq!(sum.deadline_misses, 10);
        assert_eq!(sum.worst_misses.len(), 10);
        assert!(sum.worst_misses.iter().all(|m| m.lateness_ns == 300_000));
        assert!((sum.wake_latency.p50_us - 50.0).abs() < 0.1);
        let counted: u64 = sum.compute_histogram.iter().map(|b| b.count).sum();
        assert_eq!(counted, 100, "every cycle is in one bucket");
        let over_ms: u64 = sum
            .compute_histogram
            .iter()
            .filter(|b| b.upper_us > 1000.0)
            .map(|b| b.count)
            .sum();
        assert_eq!(over_ms, 10, "the 1.25 ms cycles are in buckets above 1 ms");
    }

    #[test]
    fn only_the_worst_misses_are_kept() {
        let mut s = CycleStats::new();
        for k in 0..100u64 {
            s.record(k, 0, 0, 1_000_000 + k * 1000, 1_000_000);
        }
        let sum = s.summary("c", "realtime", 1000.0);
        assert_eq!(sum.deadline_misses, 99);
        assert_eq!(sum.worst_misses.len(), WORST_KEPT);
        assert_eq!(sum.worst_misses[0].cycle, 99);
    }
}
