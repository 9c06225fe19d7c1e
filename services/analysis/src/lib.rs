//! Offline analysis of finished runs: everything that reads a run folder once its processes
//! have stopped. Nothing here runs in (or is linked by) a realtime process.
//!
//! - [`judge`]: the automatic success criteria of the three tasks, on the ink trace.
//! - [`summary`]: one trial's JSON summary (`summary.json`): verdict, task measures, tracking.
//! - [`plot`]: one trial's at-a-glance PNG (`plot.png`).
//! - [`report`]: the deadline-miss report of a run (`report.json`, `report.txt`), built from
//!   the timing files and the supervisor's `events.json`; [`jitter`] draws its histograms and
//!   [`reporting`] writes both for a trial or every trial of a set.
//! - [`demonstration`]: what a demonstration carries of the person (master lead,
//!   fluctuation across the restraint), per trial and per set (`demonstrations.json`).
//! - [`eval`]: a validation sweep's verdicts, tables in the paper's layout and picture.

pub mod demonstration;
pub mod eval;
pub mod jitter;
pub mod judge;
pub mod plot;
pub mod report;
pub mod reporting;
pub mod summary;

pub use report::RunReport;
