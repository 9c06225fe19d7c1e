//! Section 5: lockstep speed of a 3 s drawing trial through the real processes against the same
//! simulator and controller in one process (the teleop bench's approach), and training time per
//! epoch from `onnx/bench-train.sh` run now.

use crate::stats::median;
use anyhow::{bail, Context};
use controller::core::{BilateralController, ControllerConfig};
use shared::task::{Condition, ReferenceLine};
use sim::{SimConfig, Simulator};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// Simulated seconds of the lockstep trial.
pub const TRIAL_S: f64 = 3.0;

fn in_process(seed: u64) -> anyhow::Result<f64> {
    let cond = Condition::Drawing {
        inclination_deg: 20.0,
        line: ReferenceLine::B,
    };
    let t0 = Instant::now();
    let mut sim = Simulator::new(SimConfig::new(cond, seed))?;
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &sim.sensor());
    loop {
        let s = sim.sensor();
        let out = ctrl.step(&s);
        sim.step(&out.command);
        if s.flags & shared::msg::SensorSample::FLAG_LAST != 0 {
            break;
        }
    }
    Ok(t0.elapsed().as_secs_f64())
}

/// (processes start to exit, in-process) wall seconds, medians of `trials`.
pub fn lockstep(bin_dir: &Path, trials: usize) -> anyhow::Result<(f64, f64)> {
    let out = tempfile::tempdir()?;
    let mut procs = Vec::new();
    for i in 0..trials {
        let dir = out.path().join(format!("l{i}"));
        let o = Command::new(bin_dir.join("bilateral"))
            .args([
                "teleop",
                "--task",
                "drawing",
                "--condition",
                "inclination=20",
            ])
            .args(["--seed", &i.to_string()])
            .arg("--out")
            .arg(&dir)
            .output()
            .context("bilateral teleop")?;
        if !o.status.success() {
            bail!("bilateral teleop: {}", String::from_utf8_lossy(&o.stderr));
        }
        let run: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("trial-000/run.json"))?)?;
        procs.push(
            run["processes_wall_s"]
                .as_f64()
                .context("processes_wall_s")?,
        );
    }
    let mut single = (0..trials as u64)
        .map(in_process)
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok((median(&mut procs), median(&mut single)))
}

/// (teacher-forcing, autoregressive) training seconds per epoch from `bench-train.sh`.
pub fn training(repo: &Path, data: &Path, epochs: u32) -> anyhow::Result<(f64, f64)> {
    let o = Command::new("bash")
        .arg(repo.join("onnx/bench-train.sh"))
        .arg(data)
        .arg(epochs.to_string())
        .output()
        .context("bash onnx/bench-train.sh")?;
    if !o.status.success() {
        bail!("bench-train.sh: {}", String::from_utf8_lossy(&o.stderr));
    }
    let text = String::from_utf8_lossy(&o.stdout);
    let value = |mode: &str| -> anyhow::Result<f64> {
        let line = text
            .lines()
            .find(|l| l.starts_with(mode))
            .with_context(|| format!("no {mode} line in {text}"))?;
        Ok(line.split_whitespace().nth(1).context("column")?.parse()?)
    };
    Ok((value("teacher-forcing")?, value("autoregressive")?))
}
