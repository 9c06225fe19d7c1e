//! A model named on the command line, checked by the inference executable itself before any
//! process of a run starts, so a wrong file fails in a second with the contract's own message.

use crate::binaries::Binaries;
use crate::trial::ModelRun;
use anyhow::{bail, Context, Result};
use shared::task::Task;
use std::path::Path;
use std::process::Command;

/// Checks `path` against its contract and `task`; returns what the run will use.
pub fn check_model(
    bins: &Binaries,
    path: &Path,
    task: Task,
    interpolate: bool,
) -> Result<ModelRun> {
    if !path.is_file() {
        bail!("model {} does not exist", path.display());
    }
    let path = path
        .canonicalize()
        .with_context(|| format!("resolving {}", path.display()))?;
    let out = Command::new(&bins.inference)
        .arg("--check")
        .arg("--model")
        .arg(&path)
        .arg("--task")
        .arg(task.to_string())
        .output()
        .with_context(|| format!("running {}", bins.inference.display()))?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let reason = stderr
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("no message");
        // The process's log line without its timestamp and level.
        let reason = reason
            .split_once("ERROR inference: ")
            .map_or(reason, |(_, r)| r);
        bail!("model refused: {}", reason.trim());
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let contract = stdout
        .lines()
        .next()
        .and_then(|l| l.split_once(": ").map(|(_, d)| d.trim().to_string()))
        .unwrap_or_default();
    let conditions = stdout
        .lines()
        .find_map(|l| l.strip_prefix("conditions: "))
        .map(|c| c.split(',').map(|p| p.trim().to_string()).collect())
        .unwrap_or_default();
    Ok(ModelRun {
        path,
        contract,
        interpolate,
        conditions,
    })
}
