//! Section 5: lockstep speed of a drawing set through the real processes — one set of
//! processes for the set, and fresh processes for every trial as before — against the same
//! simulator and controller in one process, the wall time of one model's whole validation
//! sweep per task (`bilateral eval`) both ways, and training time per epoch from
//! `onnx/bench-train.sh` run now.

use crate::stats::median;
use anyhow::{bail, Context};
use controller::core::{BilateralController, ControllerConfig};
use shared::task::{Condition, ReferenceLine, Task};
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

/// Where the in-process trial's time goes: (the simulator's steps alone, the controller's
/// steps alone), wall seconds, medians of `trials` seeds. Each trial is stepped once untimed as
/// [`in_process`] does, recording every sample and command; then a fresh simulator is stepped
/// through the recorded commands and a fresh controller through the recorded samples, so each
/// part is timed on the very trajectory of the whole (both are deterministic).
pub fn in_process_split(trials: usize) -> anyhow::Result<(f64, f64)> {
    let cond = Condition::Drawing {
        inclination_deg: 20.0,
        line: ReferenceLine::B,
    };
    let (mut sim_only, mut ctrl_only) = (vec![], vec![]);
    for seed in 0..trials as u64 {
        let mut sim = Simulator::new(SimConfig::new(cond, seed))?;
        let mut ctrl = BilateralController::new(ControllerConfig::default(), &sim.sensor());
        let (mut samples, mut commands) = (Vec::with_capacity(4096), Vec::with_capacity(4096));
        loop {
            let s = sim.sensor();
            let out = ctrl.step(&s);
            sim.step(&out.command);
            samples.push(s);
            commands.push(out.command);
            if s.flags & shared::msg::SensorSample::FLAG_LAST != 0 {
                break;
            }
        }
        let mut sim = Simulator::new(SimConfig::new(cond, seed))?;
        let t0 = Instant::now();
        for command in &commands {
            std::hint::black_box(sim.step(command));
        }
        sim_only.push(t0.elapsed().as_secs_f64());
        let mut ctrl = BilateralController::new(ControllerConfig::default(), &samples[0]);
        let t0 = Instant::now();
        for sample in &samples {
            std::hint::black_box(ctrl.step(sample));
        }
        ctrl_only.push(t0.elapsed().as_secs_f64());
    }
    Ok((median(&mut sim_only), median(&mut ctrl_only)))
}

/// The error for a set command that exited unsuccessfully: its exit status, the verdict lines
/// it printed (how many trials were lost or ended in safe stop, and where the evidence is),
/// its warnings, and the output folder, kept rather than deleted so the lost trial can be
/// read (a set's exit status 1 means a trial faulted, not that the command broke).
fn command_failed(what: &str, o: &std::process::Output, out: tempfile::TempDir) -> anyhow::Error {
    let kept = out.keep();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    let last = |text: &str, n: usize, keep: &dyn Fn(&str) -> bool| {
        let lines: Vec<&str> = text.lines().filter(|l| keep(l)).collect();
        lines[lines.len().saturating_sub(n)..].join("\n  ")
    };
    anyhow::anyhow!(
        "{what} exited with {}; its output folder is kept in {}\n  {}\n  {}",
        o.status,
        kept.display(),
        last(&stdout, 6, &|_| true),
        last(&stderr, 10, &|l| l.contains("WARN") || l.contains("ERROR")),
    )
}

/// `--config` text that makes a lockstep set start fresh processes for every trial (what
/// every set did before sets ran through one set of processes).
pub const PER_TRIAL_CONFIG: &str = "[supervisor]\nprocesses_per_trial = true\n";

/// A lockstep drawing set as `bilateral teleop` runs it.
#[derive(Debug, Clone, Copy)]
pub struct SetSpeed {
    /// Median per trial of the processes' wall time (announcement or start to the last
    /// file written), s.
    pub processes_s: f64,
    /// Wall time of the whole command (start-up, trials, analysis, set statistics), s.
    pub command_s: f64,
}

/// A `trials`-trial lockstep drawing set, through one set of processes or (`per_trial`)
/// fresh processes for every trial.
pub fn lockstep_set(bin_dir: &Path, trials: usize, per_trial: bool) -> anyhow::Result<SetSpeed> {
    let out = tempfile::tempdir()?;
    let dir = out.path().join("set");
    let config = out.path().join("per-trial.toml");
    std::fs::write(&config, PER_TRIAL_CONFIG)?;
    let mut command = Command::new(bin_dir.join("bilateral"));
    if per_trial {
        command.arg("--config").arg(&config);
    }
    let t0 = Instant::now();
    let o = command
        .args([
            "teleop",
            "--task",
            "drawing",
            "--condition",
            "inclination=20",
        ])
        .args(["--trials", &trials.to_string(), "--seed", "1"])
        .arg("--out")
        .arg(&dir)
        .output()
        .context("bilateral teleop")?;
    let command_s = t0.elapsed().as_secs_f64();
    if !o.status.success() {
        return Err(command_failed("bilateral teleop", &o, out));
    }
    let mut procs = Vec::with_capacity(trials);
    for i in 0..trials {
        let run: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
            dir.join(format!("trial-{i:03}/run.json")),
        )?)?;
        procs.push(
            run["processes_wall_s"]
                .as_f64()
                .context("processes_wall_s")?,
        );
    }
    Ok(SetSpeed {
        processes_s: median(&mut procs),
        command_s,
    })
}

/// Wall seconds of the same 3 s drawing trial stepped in one process (simulator and
/// controller, no IPC), median of `trials` seeds.
pub fn in_process_median(trials: usize) -> anyhow::Result<f64> {
    let mut single = (0..trials as u64)
        .map(in_process)
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(median(&mut single))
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

/// One model's whole validation sweep of `task` (`bilateral eval`, `trials` per condition,
/// `jobs` at a time, lockstep): (wall seconds of the command, simulated seconds it covered).
pub fn eval_sweep(
    bin_dir: &Path,
    task: Task,
    model: &Path,
    trials: usize,
    jobs: usize,
    per_trial: bool,
) -> anyhow::Result<(f64, f64)> {
    let out = tempfile::tempdir()?;
    let config = out.path().join("per-trial.toml");
    std::fs::write(&config, PER_TRIAL_CONFIG)?;
    let mut command = Command::new(bin_dir.join("bilateral"));
    if per_trial {
        command.arg("--config").arg(&config);
    }
    let sweep = out.path().join("sweep");
    let t0 = Instant::now();
    let o = command
        .args(["eval", "--task", &task.to_string(), "--model"])
        .arg(model)
        .args(["--trials", &trials.to_string(), "--jobs", &jobs.to_string()])
        .arg("--out")
        .arg(&sweep)
        .output()
        .context("bilateral eval")?;
    let wall_s = t0.elapsed().as_secs_f64();
    if !o.status.success() {
        return Err(command_failed("bilateral eval", &o, out));
    }
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sweep.join("results.json"))?)?;
    let n = results["trials"].as_array().map_or(0, Vec::len);
    Ok((wall_s, n as f64 * task.validation_duration_s()))
}

/// The model a task's sweep row uses: the first shipped `<task>-…sm2sm-ar.onnx` (the
/// proposed method), if any.
pub fn sweep_model(models: &Path, task: Task) -> Option<std::path::PathBuf> {
    let mut found: Vec<_> = std::fs::read_dir(models)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name().is_some_and(|n| {
                let n = n.to_string_lossy();
                n.starts_with(&format!("{task}-")) && n.ends_with("sm2sm-ar.onnx")
            })
        })
        .collect();
    found.sort();
    found.into_iter().next()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::ExitStatusExt;

    #[test]
    fn a_failed_set_names_its_verdict_and_keeps_its_folder() {
        let out = tempfile::tempdir().unwrap();
        std::fs::write(out.path().join("evidence"), "x").unwrap();
        let o = std::process::Output {
            status: std::process::ExitStatus::from_raw(1 << 8),
            stdout: b"30 trials of drawing: 29 successful (96.7 %), in set\n1 of 30 trials were LOST (a process failed)\nexit status 1\n".to_vec(),
            stderr: b"INFO trial 0: processes\nWARN trial 7: recorder: no world sample\nINFO trial 8\n".to_vec(),
        };
        let message = command_failed("bilateral teleop", &o, out).to_string();
        assert!(message.contains("exited with exit status: 1"), "{message}");
        assert!(message.contains("1 of 30 trials were LOST"), "{message}");
        assert!(
            message.contains("WARN trial 7: recorder: no world sample"),
            "{message}"
        );
        assert!(!message.contains("INFO trial 8"), "{message}");
        let kept = message
            .split("kept in ")
            .nth(1)
            .and_then(|rest| rest.lines().next())
            .unwrap();
        assert!(Path::new(kept).join("evidence").exists(), "{message}");
        std::fs::remove_dir_all(kept).unwrap();
    }
}
