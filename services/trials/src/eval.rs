//! `bilateral eval`: the paper's validation protocol for one task, run for every model given,
//! in lockstep through the real processes, several trials at a time; then the success table in
//! the paper's layout (markdown and JSON, the paper's real-robot figures beside ours) and a
//! picture of what every model drew, both written by `analysis::eval`.

use crate::binaries::Binaries;
use crate::trial::{ModelRun, TrialPlan, TrialRunner};
use analysis::eval::{EvalTrial, Sweep, SweepModel};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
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
