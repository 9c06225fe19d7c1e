//! Rows of the result table: our figure, its baseline from the same run, and their ratio;
//! printed as text and written as JSON.

use crate::stats::Pct;
use serde::Serialize;

/// One side of a row: a latency distribution or a single value.
#[derive(Debug, Clone, Serialize)]
pub struct Entry {
    /// What was measured.
    pub name: String,
    /// The distribution, µs (latency rows).
    pub pct: Option<Pct>,
    /// The value (throughput rows), in `unit`.
    pub value: Option<f64>,
}

impl Entry {
    /// A latency entry.
    pub fn lat(name: impl Into<String>, pct: Pct) -> Self {
        Self {
            name: name.into(),
            pct: Some(pct),
            value: None,
        }
    }

    /// A single-value entry.
    pub fn value(name: impl Into<String>, value: f64) -> Self {
        Self {
            name: name.into(),
            pct: None,
            value: Some(value),
        }
    }

    fn figure(&self, metric: Metric) -> f64 {
        match (metric, self.pct, self.value) {
            (Metric::P50, Some(p), _) => p.p50,
            (Metric::P99, Some(p), _) => p.p99,
            (_, _, Some(v)) => v,
            _ => f64::NAN,
        }
    }
}

/// Which figure the ratio compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Metric {
    /// Medians (lower is better).
    P50,
    /// 99th percentiles (lower is better).
    P99,
    /// Values where lower is better (seconds).
    Lower,
    /// Values where higher is better (× real time).
    Higher,
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// "ipc", "wake-up", "inference", "end to end", "throughput".
    pub section: &'static str,
    /// Our figure.
    pub ours: Entry,
    /// The baseline measured in the same run.
    pub baseline: Entry,
    /// What the ratio compares.
    pub metric: Metric,
    /// Unit of the figures ("µs", "× real time", "s/epoch").
    pub unit: &'static str,
    /// ours / baseline on `metric`.
    pub ratio: f64,
    /// ours / baseline on the 99th percentiles too (latency rows compared on p50).
    pub ratio_p99: Option<f64>,
    /// Whether we do at least as well as the baseline.
    pub ours_better: bool,
    /// What else to know (equality check, missing guarantees, …).
    pub note: String,
}

impl Row {
    /// A row; the ratio and the verdict are computed here.
    pub fn new(
        section: &'static str,
        ours: Entry,
        baseline: Entry,
        metric: Metric,
        unit: &'static str,
    ) -> Self {
        let (a, b) = (ours.figure(metric), baseline.figure(metric));
        let ratio = a / b;
        let ratio_p99 = match (metric, ours.pct, baseline.pct) {
            (Metric::P50, Some(x), Some(y)) => Some(x.p99 / y.p99),
            _ => None,
        };
        let ours_better = match metric {
            Metric::Higher => a >= b,
            _ => a <= b && ratio_p99.is_none_or(|r| r <= 1.0),
        };
        Self {
            section,
            ours,
            baseline,
            metric,
            unit,
            ratio,
            ratio_p99,
            ours_better,
            note: String::new(),
        }
    }

    /// The row with a note.
    pub fn note(mut self, note: impl Into<String>) -> Self {
        self.note = note.into();
        self
    }
}

fn cells(e: &Entry) -> String {
    match (e.pct, e.value) {
        (Some(p), _) => format!(
            "{:>8.1} {:>8.1} {:>8.1} {:>8.1}",
            p.p50, p.p99, p.p999, p.max
        ),
        (_, Some(v)) => format!("{:>8.2} {:>8} {:>8} {:>8}", v, "", "", ""),
        _ => format!("{:>8} {:>8} {:>8} {:>8}", "–", "", "", ""),
    }
}

/// The table as text: per row, ours and its baseline on two lines, then the ratio.
pub fn render(rows: &[Row]) -> String {
    let mut out = String::new();
    let mut section = "";
    for r in rows {
        if r.section != section {
            section = r.section;
            out.push_str(&format!(
                "\n== {section} ==\n{:<56} {:>8} {:>8} {:>8} {:>8}\n",
                "", "p50", "p99", "p99.9", "max"
            ));
        }
        out.push_str(&format!("  {:<54} {}\n", r.ours.name, cells(&r.ours)));
        out.push_str(&format!(
            "    vs {:<50} {}\n",
            r.baseline.name,
            cells(&r.baseline)
        ));
        let metric = match (r.metric, r.ratio_p99) {
            (Metric::P50, Some(p99)) => format!("p50 {:.2}, p99 {p99:.2}", r.ratio),
            (Metric::P50, None) => format!("p50 {:.2}", r.ratio),
            (Metric::P99, _) => format!("p99 {:.2}", r.ratio),
            _ => format!("{:.2}", r.ratio),
        };
        out.push_str(&format!(
            "    ours/baseline ({}): {metric}  {}{}\n",
            r.unit,
            if r.ours_better {
                "ours better or equal"
            } else {
                "BASELINE BETTER"
            },
            if r.note.is_empty() {
                String::new()
            } else {
                format!("  [{}]", r.note)
            }
        ));
    }
    out
}
