//! The deadline-miss report of a run: per process the cycles, misses and latency percentiles,
//! the worst cycles with the time they happened, then every fault, safe stop and exit in
//! order. Built from what the run left in its folder (`timing-*.json` written by each periodic
//! process, `events.json` written by the supervisor), so it can be rebuilt at any time.

use serde::{Deserialize, Serialize};
use shared::msg::FaultFlags;
use shared::timing::{Percentiles, TimingSummary};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
pub use supervisor::events::{EventEntry, EventLog, ExitEntry, EVENTS_FILE};

/// Name of the report files in a run folder.
pub const REPORT_JSON: &str = "report.json";
/// Text form of the report.
pub const REPORT_TXT: &str = "report.txt";
/// Worst cycles listed per process in the text report.
const WORST_SHOWN: usize = 5;
/// Deadline-miss events listed one by one in the JSON (the rest are counted).
const MISSES_LISTED: usize = 1000;

/// One worst cycle, for people.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorstCycle {
    /// Cycle number.
    pub cycle: u64,
    /// Seconds into the process's loop.
    pub t_s: f64,
    /// How late it finished, µs.
    pub lateness_us: f64,
}

/// One periodic process's timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessTiming {
    /// "controller", "inference".
    pub process: String,
    /// Clock mode.
    pub clock: String,
    /// Period, µs.
    pub period_us: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that finished after their deadline.
    pub deadline_misses: u64,
    /// Periods a stall overran without a cycle (counted by the miss policy as misses).
    #[serde(default)]
    pub skipped_periods: u64,
    /// Misses per cycle.
    pub miss_rate: f64,
    /// Wake-up latency, µs.
    pub wake_latency: Percentiles,
    /// Compute time, µs.
    pub compute: Percentiles,
    /// The worst cycles.
    pub worst: Vec<WorstCycle>,
}

impl From<&TimingSummary> for ProcessTiming {
    fn from(s: &TimingSummary) -> Self {
        Self::on_time_base(s, s.first_due_ns)
    }
}

impl ProcessTiming {
    /// The process's timing with its worst cycles timed from `origin_ns` (monotonic): the
    /// run's start where the event log gives it, so a miss and the events around it share one
    /// time base, else the process's own first tick.
    fn on_time_base(s: &TimingSummary, origin_ns: u64) -> Self {
        Self {
            process: s.process.clone(),
            clock: s.clock.clone(),
            period_us: s.period_us,
            cycles: s.cycles,
            deadline_misses: s.deadline_misses,
            skipped_periods: s.skipped_periods,
            miss_rate: s.deadline_misses as f64 / s.cycles.max(1) as f64,
            wake_latency: s.wake_latency,
            compute: s.compute,
            worst: s
                .worst_misses
                .iter()
                .map(|m| WorstCycle {
                    cycle: m.cycle,
                    t_s: m.due_ns.saturating_sub(origin_ns) as f64 / 1e9,
                    lateness_us: m.lateness_ns as f64 / 1e3,
                })
                .collect(),
        }
    }
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// The run folder.
    pub run: PathBuf,
    /// One line: is this run clean, and if not, the headline.
    pub verdict: String,
    /// Per periodic process.
    pub processes: Vec<ProcessTiming>,
    /// Safe stops and faults in order.
    pub faults: Vec<EventEntry>,
    /// Deadline-miss events (the first ones; `misses_not_listed` counts the rest).
    pub misses: Vec<EventEntry>,
    /// Deadline-miss events beyond those listed.
    pub misses_not_listed: u64,
    /// How each process ended.
    pub exits: Vec<ExitEntry>,
    /// Every fault bit the controller raised in the recording (summary.json `faults`), in
    /// words; absent when none was, or the trial has no summary yet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorded_faults: Option<String>,
}

/// The fault bits of the trial's recording (summary.json `faults`), if it has a summary.
fn recorded_fault_bits(dir: &Path) -> Option<FaultFlags> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let bits = v.get("faults")?.as_u64()?;
    (bits != 0).then(|| FaultFlags::from_bits(bits as u32))
}

/// Why a report could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The folder has neither timing files nor an event log.
    #[error("{} holds no run: no timing-*.json and no {EVENTS_FILE}", .0.display())]
    NotARun(PathBuf),
    /// A file could not be read or parsed.
    #[error("{}: {reason}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, ReportError> {
    let err = |reason: String| ReportError::File {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    serde_json::from_str(&text).map_err(|e| err(e.to_string()))
}

/// The timing summaries a run folder holds (`timing-<process>.json`), controller first.
pub fn read_timings(dir: &Path) -> Result<Vec<TimingSummary>, ReportError> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| ReportError::File {
            path: dir.to_path_buf(),
            reason: e.to_string(),
        })?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            let name = p.file_name().map(|n| n.to_string_lossy().to_string());
            name.is_some_and(|n| n.starts_with("timing-") && n.ends_with(".json"))
        })
        .collect();
    paths.sort_by_key(|p| !p.to_string_lossy().contains("controller"));
    paths.iter().map(|p| read_json(p)).collect()
}

impl RunReport {
    /// Builds the report of the run in `dir`.
    pub fn build(dir: &Path) -> Result<Self, ReportError> {
        let timings = read_timings(dir)?;
        let events_path = dir.join(EVENTS_FILE);
        let log: EventLog = if events_path.is_file() {
            read_json(&events_path)?
        } else {
            EventLog::default()
        };
        if timings.is_empty() && !events_path.is_file() {
            return Err(ReportError::NotARun(dir.to_path_buf()));
        }
        let processes: Vec<ProcessTiming> = timings
            .iter()
            .map(|t| match log.started_ns {
                0 => ProcessTiming::from(t),
                start => ProcessTiming::on_time_base(t, start),
            })
            .collect();
        let faults: Vec<EventEntry> = log
            .events
            .iter()
            .filter(|e| e.kind == "safe stop" || e.kind == "fault")
            .cloned()
            .collect();
        let all_misses: Vec<&EventEntry> = log
            .events
            .iter()
            .filter(|e| e.kind == "deadline miss")
            .collect();
        let misses: Vec<EventEntry> = all_misses
            .iter()
            .take(MISSES_LISTED)
            .map(|e| (*e).clone())
            .collect();
        let misses_not_listed = (all_misses.len() - misses.len()) as u64 + log.events_dropped;
        let recorded = recorded_fault_bits(dir);
        let verdict = verdict(&processes, &faults, &log.exits, recorded);
        Ok(Self {
            run: dir.to_path_buf(),
            verdict,
            processes,
            faults,
            misses,
            misses_not_listed,
            exits: log.exits,
            recorded_faults: recorded.map(|f| f.describe()),
        })
    }

    /// Writes `report.json` and `report.txt` into the run folder.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let json = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(dir.join(REPORT_JSON), json)?;
        std::fs::write(dir.join(REPORT_TXT), self.text())
    }

    /// The report as a person reads it.
    pub fn text(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(t, "run {}", self.run.display());
        let _ = writeln!(t, "{}", self.verdict);
        let _ = writeln!(t);
        let _ = writeln!(
            t,
            "{:<11} {:>8} {:>9} {:>7}  {:>33}  {:>33}",
            "process",
            "period",
            "cycles",
            "misses",
            "wake-up µs p50/p99/p99.9/max",
            "compute µs p50/p99/p99.9/max"
        );
        let pct = |p: &Percentiles| {
            if p.count == 0 {
                "–".to_string()
            } else {
                format!(
                    "{:.0}/{:.0}/{:.0}/{:.0}",
                    p.p50_us, p.p99_us, p.p999_us, p.max_us
                )
            }
        };
        for p in &self.processes {
            let _ = writeln!(
                t,
                "{:<11} {:>6.0}ms {:>9} {:>7}  {:>33}  {:>33}",
                p.process,
                p.period_us / 1e3,
                p.cycles,
                p.deadline_misses,
                pct(&p.wake_latency),
                pct(&p.compute)
            );
        }
        for p in self.processes.iter().filter(|p| !p.worst.is_empty()) {
            let _ = writeln!(t);
            let _ = writeln!(t, "worst {} cycles:", p.process);
            for w in p.worst.iter().take(WORST_SHOWN) {
                let _ = writeln!(
                    t,
                    "  cycle {:>8} at {:>8.3} s  {:>9.0} µs late",
                    w.cycle, w.t_s, w.lateness_us
                );
            }
        }
        if !self.faults.is_empty() {
            let _ = writeln!(t);
            let _ = writeln!(t, "faults and safe stops:");
            for f in &self.faults {
                let _ = writeln!(
                    t,
                    "  {:>8.3} s  {:<10} {:<10} cycle {:>7}  {}",
                    f.t_s, f.process, f.kind, f.cycle, f.what
                );
            }
        }
        if !self.exits.is_empty() {
            let _ = writeln!(t);
            let _ = writeln!(t, "processes:");
            for x in &self.exits {
                let how = if x.stopped_by_supervisor {
                    "stopped by the supervisor"
                } else if x.success {
                    "finished"
                } else {
                    "FAILED"
                };
                let _ = writeln!(
                    t,
                    "  {:>8.3} s  {:<10} {:<26} {}",
                    x.t_s, x.role, how, x.status
                );
            }
        }
        t
    }
}

fn verdict(
    processes: &[ProcessTiming],
    faults: &[EventEntry],
    exits: &[ExitEntry],
    recorded: Option<FaultFlags>,
) -> String {
    let mut parts = Vec::new();
    for p in processes.iter().filter(|p| p.skipped_periods > 0) {
        parts.push(format!(
            "{} skipped {} whole periods in stalls",
            p.process, p.skipped_periods
        ));
    }
    for p in processes {
        if p.deadline_misses > 0 {
            let worst = p.worst.first();
            parts.push(format!(
                "{} missed {} of {} deadlines ({:.3} %){}",
                p.process,
                p.deadline_misses,
                p.cycles,
                100.0 * p.miss_rate,
                worst
                    .map(|w| format!(", worst {:.0} µs late at {:.3} s", w.lateness_us, w.t_s))
                    .unwrap_or_default()
            ));
        }
    }
    if let Some(stop) = faults.iter().find(|f| f.kind == "safe stop") {
        parts.push(format!(
            "safe stop at {:.3} s by the {} ({})",
            stop.t_s, stop.process, stop.what
        ));
    }
    for x in exits
        .iter()
        .filter(|x| !x.success && !x.stopped_by_supervisor)
    {
        parts.push(format!("{} died at {:.3} s ({})", x.role, x.t_s, x.status));
    }
    if let Some(bits) = recorded {
        // Raised cycle by cycle in the recording (a joint at its soft limit, a torque
        // saturated), whether or not it led to a safe stop.
        parts.push(format!("fault bits in the recording: {}", bits.describe()));
    }
    if parts.is_empty() {
        "CLEAN: no deadline miss, no fault, every process finished".into()
    } else {
        format!("NOT CLEAN: {}", parts.join("; "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::msg::{ControlEvent, EventKind, FaultFlags, ProcessKind};
    use shared::timing::CycleStats;
    use supervisor::{ChildExit, RunRecord};

    #[test]
    fn fault_bits_in_the_recording_are_never_clean() {
        // No event, no miss, every process finished — but the slave spent the run at its
        // joint limit with its torque saturated (a model that declares huge ranges).
        let dir = tempfile::tempdir().unwrap();
        let summary = CycleStats::new().summary("controller", "lockstep", 1000.0);
        std::fs::write(
            dir.path().join("timing-controller.json"),
            serde_json::to_string(&summary).unwrap(),
        )
        .unwrap();
        EventLog::from_record(&RunRecord::default())
            .write(dir.path())
            .unwrap();
        let clean = RunReport::build(dir.path()).unwrap();
        assert!(clean.verdict.starts_with("CLEAN"), "{}", clean.verdict);
        let bits = (FaultFlags::JOINT_LIMIT | FaultFlags::TORQUE_LIMITED).bits();
        std::fs::write(
            dir.path().join("summary.json"),
            format!("{{\"faults\": {bits}}}"),
        )
        .unwrap();
        let r = RunReport::build(dir.path()).unwrap();
        assert!(
            r.verdict.starts_with("NOT CLEAN") && r.verdict.contains("joint limit"),
            "{}",
            r.verdict
        );
        assert!(r
            .recorded_faults
            .as_deref()
            .is_some_and(|f| f.contains("torque limited")));
    }

    #[test]
    fn misses_faults_and_deaths_reach_the_verdict_and_the_text() {
        let dir = tempfile::tempdir().unwrap();
        let mut stats = CycleStats::new();
        for k in 0..1000u64 {
            let due = 5_000_000_000 + k * 1_000_000;
            let late = if k == 700 { 2_500_000 } else { 100_000 };
            stats.record(k, due, due + 50_000, due + late, due + 1_000_000);
        }
        let summary = stats.summary("controller", "realtime", 1000.0);
        std::fs::write(
            dir.path().join("timing-controller.json"),
            serde_json::to_string(&summary).unwrap(),
        )
        .unwrap();
        let record = RunRecord {
            started_ns: 5_000_000_000,
            events: vec![ControlEvent {
                cycle: 812,
                timestamp_ns: 5_812_000_000,
                kind: EventKind::SafeStop as u32,
                source: ProcessKind::Controller as u32,
                code: FaultFlags::INFERENCE_STALE.bits(),
                ..Default::default()
            }],
            events_dropped: 0,
            exits: vec![ChildExit {
                role: "inference",
                status: "signal: 9 (SIGKILL)".into(),
                success: false,
                at_ns: 5_750_000_000,
                stopped_by_supervisor: false,
            }],
        };
        EventLog::from_record(&record).write(dir.path()).unwrap();
        let r = RunReport::build(dir.path()).unwrap();
        assert_eq!(r.processes[0].deadline_misses, 1);
        assert!((r.processes[0].worst[0].t_s - 0.7).abs() < 1e-9);
        assert!((r.processes[0].worst[0].lateness_us - 1500.0).abs() < 1e-6);
        assert!(r.verdict.starts_with("NOT CLEAN"), "{}", r.verdict);
        assert!(
            r.verdict.contains("controller missed 1 of 1000 deadlines"),
            "{}",
            r.verdict
        );
        assert!(
            r.verdict
                .contains("safe stop at 0.812 s by the controller (slave held: inference stale)"),
            "{}",
            r.verdict
        );
        assert!(
            r.verdict.contains("inference died at 0.750 s"),
            "{}",
            r.verdict
        );
        let text = r.text();
        assert!(
            text.contains("cycle      700 at    0.700 s       1500 µs late"),
            "{text}"
        );
        r.write(dir.path()).unwrap();
        let back: RunReport = read_json(&dir.path().join(REPORT_JSON)).unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn an_empty_folder_is_not_a_run() {
        let dir = tempfile::tempdir().unwrap();
        let e = RunReport::build(dir.path()).unwrap_err().to_string();
        assert!(e.contains("holds no run"), "{e}");
    }
}
