//! `bilateral eval`: the paper's validation protocol for one task, run for every model given,
//! in lockstep through the real processes, several trials at a time; then the success table in
//! the paper's layout (markdown and JSON, the paper's real-robot figures beside ours) and a
//! picture of what every model drew, both written by `analysis::eval`.

use crate::binaries::Binaries;
use crate::trial::{ModelRun, TrialPlan, TrialRunner};
use analysis::eval::{EvalTrial, Sweep, SweepModel};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use shared::clock::ClockMode;
use shared::config::SystemConfig;
use shared::task::Task;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalRequest {
    /// The task (its validation protocol).
    pub task: Task,
    /// The models, each checked against its contract.
    pub models: Vec<ModelRun>,
    /// Trials per validation condition (the paper: 3).
    pub trials_per_condition: usize,
    /// Seed of the first trial of each model (trial i uses seed + i, the same for every model,
    /// so every model meets the same plants).
    pub seed: u64,
    /// Trials run at once.
    pub jobs: usize,
    /// Output folder.
    pub out: PathBuf,
    /// Processes and policies.
    pub config: SystemConfig,
}

/// A model's name in the sweep: its file stem (e.g. `erasing-2layers-sm2sm-ar`).
fn model_name(m: &ModelRun) -> String {
    analysis::eval::file_stem_name(&m.path)
}

impl EvalRequest {
    /// The sweep as the analysis describes it (without the processes' configuration).
    pub fn sweep(&self) -> Sweep {
        Sweep {
            task: self.task,
            models: self
                .models
                .iter()
                .map(|m| SweepModel {
                    path: m.path.clone(),
                    contract: m.contract.clone(),
                })
                .collect(),
            trials_per_condition: self.trials_per_condition,
            seed: self.seed,
            jobs: self.jobs,
            out: self.out.clone(),
        }
    }
}

/// What the trials in a model's folder of a sweep were run with (`sweep.json` there). A rerun
/// resumes them only when it would run the very same trials: the trial folders are named by
/// index, and a trial's condition and seed follow from the seed, the trials per condition and
/// the model's conditions, so a rerun with another model file (retrained under the same name),
/// seed, count or configuration would otherwise mix two sweeps in one table without a word.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct SweepStamp {
    model_sha256: String,
    seed: u64,
    trials_per_condition: usize,
    config: SystemConfig,
}

const SWEEP_STAMP: &str = "sweep.json";

impl SweepStamp {
    fn of(req: &EvalRequest, model: &ModelRun) -> Result<Self> {
        let bytes = std::fs::read(&model.path)
            .with_context(|| format!("reading the model {}", model.path.display()))?;
        let model_sha256 = Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        Ok(Self {
            model_sha256,
            seed: req.seed,
            trials_per_condition: req.trials_per_condition,
            config: req.config.clone(),
        })
    }

    /// Writes the stamp into a new model folder, or checks it against the one there.
    fn claim(&self, dir: &Path) -> Result<()> {
        let path = dir.join(SWEEP_STAMP);
        let again = "choose another --out, or remove that folder to run its trials again";
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                let before: SweepStamp = serde_json::from_str(&text)
                    .with_context(|| format!("{}: not a sweep stamp; {again}", path.display()))?;
                let mut differ = Vec::new();
                if before.model_sha256 != self.model_sha256 {
                    differ.push("another model file (its content differs)".to_string());
                }
                if before.seed != self.seed {
                    differ.push(format!("--seed {} (now {})", before.seed, self.seed));
                }
                if before.trials_per_condition != self.trials_per_condition {
                    differ.push(format!(
                        "--trials {} (now {})",
                        before.trials_per_condition, self.trials_per_condition
                    ));
                }
                if before.config != self.config {
                    differ.push("another --config".to_string());
                }
                if !differ.is_empty() {
                    bail!(
                        "{} holds trials run with {}: {again}",
                        dir.display(),
                        differ.join(", ")
                    );
                }
                Ok(())
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let unstamped = std::fs::read_dir(dir)
                    .with_context(|| format!("reading {}", dir.display()))?
                    .filter_map(|entry| entry.ok())
                    .any(|entry| entry.file_name().to_string_lossy().starts_with("trial-"));
                if unstamped {
                    bail!(
                        "{} holds trials from before sweeps were stamped ({SWEEP_STAMP}): which \
                         model and seed ran them cannot be checked; {again}",
                        dir.display()
                    );
                }
                let tmp = dir.join(format!(".{SWEEP_STAMP}.tmp"));
                std::fs::write(&tmp, serde_json::to_string_pretty(self)?)
                    .with_context(|| format!("writing {}", tmp.display()))?;
                std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))
            }
            Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
        }
    }
}

/// Runs the sweep; returns every trial's outcome (also written to `results.json`).
pub fn eval(req: &EvalRequest) -> Result<Vec<EvalTrial>> {
    let bins = Binaries::beside_current_exe()?;
    let conditions = req.task.validation_conditions();
    let duration_s = req.task.validation_duration_s();
    std::fs::create_dir_all(&req.out)
        .with_context(|| format!("cannot create the output folder {}", req.out.display()))?;
    // Held until the sweep ends: a second sweep into the same folder is refused at once.
    let _lock = crate::lock::lock_run_folder(&req.out)?;
    let mut queue = VecDeque::new();
    for (m, model) in req.models.iter().enumerate() {
        let dir = req.out.join(model_name(model));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        SweepStamp::of(req, model)?.claim(&dir)?;
        let mut index = 0;
        // A model trained for some conditions only (a per-letter writing model) is validated
        // on those; the table pools the models of one variant.
        for condition in conditions.iter().filter(|c| model.trained_for(c)) {
            for _ in 0..req.trials_per_condition {
                queue.push_back((
                    m,
                    TrialPlan {
                        index,
                        condition: *condition,
                        seed: req.seed.wrapping_add(index as u64),
                        clock: ClockMode::Lockstep,
                        duration_s,
                        model: Some(model.clone()),
                        tag: (m * 100_000 + index) as u64,
                    },
                ));
                index += 1;
            }
        }
    }
    let total = queue.len();
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} trials  {per_sec}  eta {eta}  {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let queue = Mutex::new(queue);
    let results = Mutex::new(Vec::with_capacity(total));
    let first_error = Mutex::new(None::<anyhow::Error>);
    let t0 = Instant::now();
    std::thread::scope(|s| {
        for job in 0..req.jobs.max(1) {
            let (bins, queue, results, first_error, bar) =
                (&bins, &queue, &results, &first_error, &bar);
            // Each job runs its trials through one set of processes per model (started again
            // after a trial whose processes failed).
            s.spawn(move || {
                let mut runner = TrialRunner::new(bins, &req.config, job);
                loop {
                    if shared::process::termination_requested() {
                        return;
                    }
                    let Some((m, plan)) = queue.lock().expect("queue").pop_front() else {
                        return;
                    };
                    let model = &req.models[m];
                    let name = model_name(model);
                    let dir = req.out.join(&name);
                    let outcome = trial_outcome(&mut runner, req, &dir, &name, &plan);
                    match outcome {
                        Ok(t) => {
                            bar.set_message(format!("{name} {}", t.condition));
                            results.lock().expect("results").push(t);
                        }
                        Err(e) => {
                            first_error.lock().expect("error").get_or_insert(e);
                            queue.lock().expect("queue").clear();
                        }
                    }
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    if let Some(e) = first_error.into_inner().expect("error") {
        return Err(e);
    }
    let mut results = results.into_inner().expect("results");
    if results.len() < total {
        bail!(
            "interrupted after {} of {total} trials; rerun the same command to resume",
            results.len()
        );
    }
    results.sort_by(|a, b| (&a.model, &a.dir).cmp(&(&b.model, &b.dir)));
    let wall_s = t0.elapsed().as_secs_f64();
    analysis::eval::write(&req.sweep(), &results, wall_s)?;
    Ok(results)
}

/// One trial: reuses a finished folder (resume), else runs it. A run that fails (the model's
/// prediction refused, a process lost) is the model's failure, recorded with its reason.
fn trial_outcome(
    runner: &mut TrialRunner<'_>,
    req: &EvalRequest,
    dir: &Path,
    name: &str,
    plan: &TrialPlan,
) -> Result<EvalTrial> {
    let final_dir = plan.final_dir(dir);
    let judged = |reused: bool| {
        EvalTrial::judged(
            req.task,
            name,
            plan.condition.to_string(),
            plan.seed,
            final_dir.clone(),
            reused,
        )
    };
    if final_dir.join("summary.json").is_file() {
        return judged(true);
    }
    match runner.run(dir, plan) {
        Ok(Some(_)) => judged(false),
        Ok(None) => bail!("interrupted"),
        Err(e) => Ok(EvalTrial::failed(
            req.task,
            name,
            plan.condition.to_string(),
            plan.seed,
            final_dir,
            Some(run_error_reason(&format!("{e:#}"))),
        )),
    }
}

/// The failed process's own last words (the end of its log) if the error carries them, else
/// the error's first line.
fn run_error_reason(text: &str) -> String {
    let first = text.lines().next().unwrap_or("").trim();
    let last = text
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("")
        .trim();
    let last = last.split_once("ERROR ").map_or(last, |(_, rest)| rest);
    if last == first {
        first.to_string()
    } else {
        let role = first
            .split_once("): ")
            .map_or(first, |(_, rest)| rest)
            .split(';')
            .next()
            .unwrap_or(first);
        format!("{role}: {last}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stamp(seed: u64) -> SweepStamp {
        SweepStamp {
            model_sha256: "ab".repeat(32),
            seed,
            trials_per_condition: 3,
            config: SystemConfig::default(),
        }
    }

    #[test]
    fn a_rerun_resumes_only_the_same_sweep() {
        let dir = tempfile::tempdir().expect("tempdir");
        stamp(1)
            .claim(dir.path())
            .expect("a new folder takes the stamp");
        std::fs::create_dir(dir.path().join("trial-000")).expect("a finished trial");
        stamp(1).claim(dir.path()).expect("the same sweep resumes");

        let error = format!("{:#}", stamp(2001).claim(dir.path()).unwrap_err());
        assert!(error.contains("--seed 1 (now 2001)"), "{error}");
        let mut retrained = stamp(1);
        retrained.model_sha256 = "cd".repeat(32);
        let error = format!("{:#}", retrained.claim(dir.path()).unwrap_err());
        assert!(error.contains("another model file"), "{error}");
        let mut more = stamp(1);
        more.trials_per_condition = 6;
        let error = format!("{:#}", more.claim(dir.path()).unwrap_err());
        assert!(error.contains("--trials 3 (now 6)"), "{error}");
        let mut other = stamp(1);
        other.config.hardware.watchdog_ms += 1.0;
        let error = format!("{:#}", other.claim(dir.path()).unwrap_err());
        assert!(error.contains("another --config"), "{error}");
    }

    #[test]
    fn trials_without_a_stamp_are_not_resumed_blindly() {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::create_dir(dir.path().join("trial-000")).expect("an old trial");
        let error = format!("{:#}", stamp(1).claim(dir.path()).unwrap_err());
        assert!(error.contains("from before sweeps were stamped"), "{error}");
        assert!(!dir.path().join(SWEEP_STAMP).exists());
    }
}
