//! `bilateral report`: the supervisor's deadline-miss report of a run folder, written as JSON
//! and text, with the jitter histogram beside it.

use crate::jitter::{plot_jitter, JITTER_PNG};
use crate::report::RunReport;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The trial folders under `dir`: `dir` itself if it is a run, else its `trial-*` folders.
pub fn run_dirs(dir: &Path) -> Result<Vec<PathBuf>> {
    let is_run = |d: &Path| {
        d.join(crate::report::EVENTS_FILE).is_file()
            || crate::report::read_timings(d).is_ok_and(|t| !t.is_empty())
    };
    if is_run(dir) {
        return Ok(vec![dir.to_path_buf()]);
    }
    let mut trials: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read {}", dir.display()))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("trial-"))
                && is_run(p)
        })
        .collect();
    trials.sort();
    if trials.is_empty() {
        anyhow::bail!(
            "{} is neither a run (no timing-*.json, no events.json) nor a set of trials",
            dir.display()
        );
    }
    Ok(trials)
}

/// Builds the report of the run in `dir`, writes report.json, report.txt and jitter.png there,
/// and returns the text.
pub fn report(dir: &Path) -> Result<String> {
    let report = RunReport::build(dir)?;
    report
        .write(dir)
        .with_context(|| format!("writing the report into {}", dir.display()))?;
    plot_jitter(&dir.join(JITTER_PNG), dir)?;
    Ok(report.text())
}
