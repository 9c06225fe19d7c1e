//! What the supervisor writes about a run (`events.json`): every event a process reported, in
//! arrival order with its time into the run, and how each process ended. The deadline-miss
//! report is built from this file and the timing files by the offline `analysis` crate.

use crate::run::{ChildExit, RunRecord};
use serde::{Deserialize, Serialize};
use shared::msg::{ControlEvent, EventKind, FaultFlags, ModelFault, ProcessKind};
use std::path::Path;

/// Name of the supervisor's event file in a run folder.
pub const EVENTS_FILE: &str = "events.json";

/// One event as the supervisor saw it, with its time into the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventEntry {
    /// Seconds since the run started.
    pub t_s: f64,
    /// Process that reported it.
    pub process: String,
    /// "safe stop", "fault", "deadline miss", …
    pub kind: String,
    /// Control cycle (or model step's state cycle).
    pub cycle: u64,
    /// What it means, in words.
    pub what: String,
    /// Lateness for a deadline miss, µs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lateness_us: Option<f64>,
}

/// How a process of the run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExitEntry {
    /// Seconds since the run started.
    pub t_s: f64,
    /// Role.
    pub role: String,
    /// Exit status in words.
    pub status: String,
    /// Exited 0.
    pub success: bool,
    /// Stopped by the supervisor rather than on its own.
    pub stopped_by_supervisor: bool,
}

/// What the supervisor wrote about a run (`events.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct EventLog {
    /// Events in arrival order.
    pub events: Vec<EventEntry>,
    /// Events not kept (beyond the cap).
    pub events_dropped: u64,
    /// Process exits in order.
    pub exits: Vec<ExitEntry>,
    /// Monotonic time the run (or the trial of a set) started, ns: every `t_s` here counts
    /// from it, and the report puts the processes' own timing on the same time base.
    #[serde(default)]
    pub started_ns: u64,
}

fn process_name(source: u32) -> String {
    ProcessKind::from_u32(source)
        .map(|p| p.name().to_string())
        .unwrap_or_else(|| format!("process {source}"))
}

fn describe(e: &ControlEvent) -> (String, String, Option<f64>) {
    match EventKind::from_u32(e.kind) {
        Some(EventKind::SafeStop) => (
            "safe stop".into(),
            format!("slave held: {}", FaultFlags::from_bits(e.code).describe()),
            None,
        ),
        Some(EventKind::Fault) if e.source == ProcessKind::Inference as u32 => {
            let why = match ModelFault::from_u32(e.code) {
                Some(ModelFault::NonFinite) => "non-finite prediction",
                Some(ModelFault::OutOfRange) => "prediction out of the trained range",
                Some(ModelFault::Runtime) => "ONNX Runtime error",
                None => "unknown model fault",
            };
            ("fault".into(), format!("{why} at step {}", e.value), None)
        }
        Some(EventKind::Fault) => (
            "fault".into(),
            FaultFlags::from_bits(e.code).describe(),
            None,
        ),
        Some(EventKind::DeadlineMiss) => (
            "deadline miss".into(),
            format!("{:.0} µs late", e.value / 1e3),
            Some(e.value / 1e3),
        ),
        Some(EventKind::Ready) => ("ready".into(), String::new(), None),
        Some(EventKind::Finished) => ("finished".into(), String::new(), None),
        None => ("unknown".into(), format!("kind {}", e.kind), None),
    }
}

impl EventLog {
    /// The log of a finished run, times relative to its start.
    pub fn from_record(record: &RunRecord) -> Self {
        let t = |ns: u64| ns.saturating_sub(record.started_ns) as f64 / 1e9;
        let events = record
            .events
            .iter()
            .map(|e| {
                let (kind, what, lateness_us) = describe(e);
                EventEntry {
                    t_s: t(e.timestamp_ns),
                    process: process_name(e.source),
                    kind,
                    cycle: e.cycle,
                    what,
                    lateness_us,
                }
            })
            .collect();
        let exits = record
            .exits
            .iter()
            .map(|x: &ChildExit| ExitEntry {
                t_s: t(x.at_ns),
                role: x.role.to_string(),
                status: x.status.clone(),
                success: x.success,
                stopped_by_supervisor: x.stopped_by_supervisor,
            })
            .collect();
        Self {
            events,
            events_dropped: record.events_dropped,
            exits,
            started_ns: record.started_ns,
        }
    }

    /// Writes `dir/events.json`.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let json = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(dir.join(EVENTS_FILE), json)
    }
}
