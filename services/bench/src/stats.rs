//! Latency samples into a preallocated histogram, and the figures every row reports.

use hdrhistogram::Histogram;
use serde::Serialize;

/// Percentiles of one measured distribution, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Pct {
    /// Samples.
    pub count: u64,
    /// Median, µs.
    pub p50: f64,
    /// 99th percentile, µs.
    pub p99: f64,
    /// 99.9th percentile, µs.
    pub p999: f64,
    /// Maximum, µs.
    pub max: f64,
}

/// A latency histogram in ns, 1 ns to 10 s at 3 significant digits.
#[derive(Debug, Clone)]
pub struct Lat(Histogram<u64>);

impl Default for Lat {
    fn default() -> Self {
        Self::new()
    }
}

impl Lat {
    /// An empty histogram (allocates now, never while recording).
    pub fn new() -> Self {
        Self(Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds"))
    }

    /// Records one value, ns.
    #[inline]
    pub fn record(&mut self, ns: u64) {
        self.0.saturating_record(ns.max(1));
    }

    /// Records `count` values of `ns` (a histogram bucket read from elsewhere).
    pub fn record_n(&mut self, ns: u64, count: u64) {
        let _ = self.0.record_n(ns.max(1), count);
    }

    /// The percentiles, µs.
    pub fn pct(&self) -> Pct {
        let h = &self.0;
        if h.is_empty() {
            return Pct::default();
        }
        let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
        Pct {
            count: h.len(),
            p50: us(0.5),
            p99: us(0.99),
            p999: us(0.999),
            max: h.max() as f64 / 1e3,
        }
    }
}

/// Median of `v` (sorted in place); 0 for an empty slice.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
