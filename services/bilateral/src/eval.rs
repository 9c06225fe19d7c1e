//! `bilateral eval`: the paper's validation protocol for one task, run for every model given,
//! in lockstep through the real processes, several trials at a time; then the success table in
//! the paper's layout (markdown and JSON, the paper's real-robot figures beside ours) and a
//! picture of what every model drew.

use crate::binaries::Binaries;
use crate::trial::{run_trial, ModelRun, TrialPlan};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use shared::clock::ClockMode;
use shared::task::judge::Reversal;
use shared::task::Task;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;
use supervisor::config::SystemConfig;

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

/// One validation trial's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct EvalTrial {
    /// Model name (file stem, e.g. drawing-sm2sm-ar).
    pub model: String,
    /// Condition, `key=value`.
    pub condition: String,
    /// Seed.
    pub seed: u64,
    /// The judge's verdict (false when the run itself failed).
    pub success: bool,
    /// Why the run failed, if it did (a refused prediction, a lost process).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub run_error: Option<String>,
    /// The trial folder.
    pub dir: PathBuf,
    /// Taken from an earlier, interrupted or finished run of the same sweep.
    pub reused: bool,
    /// Erasing: the eraser never stopped (the paper's "kept running"; false when the run
    /// itself failed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kept_running: Option<bool>,
    /// Erasing: every reversal the judge found, in time order.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub reversals: Vec<ReversalPoint>,
    /// Writing: fraction of the ink inside the letter's outline (0 when the run failed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ink_inside_outline: Option<f64>,
}

/// One reversal of an erasing trial, as its summary.json lists it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ReversalPoint {
    /// Time from the trial's start, s.
    pub t_s: f64,
    /// Slave tip x, m.
    pub x_m: f64,
    /// Inside the success band of its side.
    pub in_band: bool,
}

/// The reversals of a summary.json (`reversal_time_s`, `reversal_x_m`). Maxima and minima
/// alternate (the judge's construction), so a reversal is a right end when it lies right of
/// its neighbour.
fn reversals_of(summary: &serde_json::Value) -> Vec<ReversalPoint> {
    let list = |k: &str| -> Vec<f64> {
        summary[k]
            .as_array()
            .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect())
            .unwrap_or_default()
    };
    let (t, x) = (list("reversal_time_s"), list("reversal_x_m"));
    let n = t.len().min(x.len());
    (0..n)
        .map(|i| {
            let other = if i + 1 < n {
                x[i + 1]
            } else if i > 0 {
                x[i - 1]
            } else {
                0.0
            };
            let r = Reversal {
                cycle: 0,
                x_m: x[i],
                right: x[i] > other,
            };
            ReversalPoint {
                t_s: t[i],
                x_m: x[i],
                in_band: r.in_band(),
            }
        })
        .collect()
}

/// A model's name in the sweep: its file stem (e.g. `erasing-2layers-sm2sm-ar`).
pub(crate) fn model_name(m: &ModelRun) -> String {
    m.path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into())
}

/// Runs the sweep; returns every trial's outcome (also written to `results.json`).
pub fn eval(req: &EvalRequest) -> Result<Vec<EvalTrial>> {
    let bins = Binaries::beside_current_exe()?;
    let conditions = req.task.validation_conditions();
    let duration_s = req.task.validation_duration_s();
    std::fs::create_dir_all(&req.out)
        .with_context(|| format!("cannot create the output folder {}", req.out.display()))?;
    let mut queue = VecDeque::new();
    for (m, model) in req.models.iter().enumerate() {
        let dir = req.out.join(model_name(model));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut index = 0;
        for condition in &conditions {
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
        for _ in 0..req.jobs.max(1) {
            s.spawn(|| loop {
                if shared::process::termination_requested() {
                    return;
                }
                let Some((m, plan)) = queue.lock().expect("queue").pop_front() else {
                    return;
                };
                let model = &req.models[m];
                let name = model_name(model);
                let dir = req.out.join(&name);
                let outcome = trial_outcome(&bins, req, &dir, &name, &plan);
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
    crate::eval_table::write_results(req, &results, wall_s)?;
    crate::eval_plot::plot(req, &results)?;
    Ok(results)
}

/// One trial: reuses a finished folder (resume), else runs it. A run that fails (the model's
/// prediction refused, a process lost) is the model's failure, recorded with its reason.
fn trial_outcome(
    bins: &Binaries,
    req: &EvalRequest,
    dir: &Path,
    name: &str,
    plan: &TrialPlan,
) -> Result<EvalTrial> {
    let final_dir = plan.final_dir(dir);
    let erasing = req.task == Task::Erasing;
    let writing = req.task == Task::Writing;
    let done = |success: bool, run_error: Option<String>| EvalTrial {
        model: name.to_string(),
        condition: plan.condition.to_string(),
        seed: plan.seed,
        success,
        run_error,
        dir: final_dir.clone(),
        reused: false,
        kept_running: erasing.then_some(false),
        reversals: Vec::new(),
        ink_inside_outline: writing.then_some(0.0),
    };
    // The verdict as the finished trial wrote it (a resumed sweep and a fresh one read the
    // same file).
    let judged = |reused: bool| -> Result<EvalTrial> {
        let path = final_dir.join("summary.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{} is not JSON", path.display()))?;
        let mut t = done(v["success"].as_bool().unwrap_or(false), None);
        t.reused = reused;
        if erasing {
            t.kept_running = Some(v["kept_running"].as_bool().unwrap_or(false));
            t.reversals = reversals_of(&v);
        }
        if writing {
            t.ink_inside_outline = Some(v["ink_inside_outline"].as_f64().unwrap_or(0.0));
        }
        Ok(t)
    };
    if final_dir.join("summary.json").is_file() {
        return judged(true);
    }
    match run_trial(bins, &req.config, dir, plan) {
        Ok(Some(_)) => judged(false),
        Ok(None) => bail!("interrupted"),
        Err(e) => Ok(done(false, Some(run_error_reason(&format!("{e:#}"))))),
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
