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
use shared::task::{Condition, ReferenceLine, Task};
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
}

/// The real-robot success rates of PAPER-NOTES.md (drawing: total over 108 trials).
fn paper_rate(task: Task, model: &str) -> Option<&'static str> {
    let variant = model.split_once('-').map(|(_, v)| v).unwrap_or(model);
    match (task, variant) {
        (Task::Drawing, "s2s-wo-ar") => Some("88.0 %"),
        (Task::Drawing, "s2s-ar") => Some("93.5 %"),
        (Task::Drawing, "s2m-wo-ar") => Some("66.7 %"),
        (Task::Drawing, "sm2sm-wo-ar") => Some("81.0 %"),
        (Task::Drawing, "sm2sm-ar") => Some("100 %"),
        _ => None,
    }
}

/// The paper's name of a variant.
fn paper_name(model: &str) -> String {
    let variant = model.split_once('-').map(|(_, v)| v).unwrap_or(model);
    match variant {
        "s2s-wo-ar" => "S2S-w/o-AR".into(),
        "s2s-ar" => "S2S-AR".into(),
        "s2m-wo-ar" => "S2M-w/o-AR".into(),
        "sm2sm-wo-ar" => "SM2SM-w/o-AR".into(),
        "sm2sm-ar" => "SM2SM-AR (proposed)".into(),
        other => other.to_string(),
    }
}

fn model_name(m: &ModelRun) -> String {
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
    write_results(req, &results, wall_s)?;
    crate::eval_plot::plot_drawing_lines(&req.out.join("lines.png"), req, &results)?;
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
    let done = |success: bool, run_error: Option<String>| EvalTrial {
        model: name.to_string(),
        condition: plan.condition.to_string(),
        seed: plan.seed,
        success,
        run_error,
        dir: final_dir.clone(),
        reused: false,
    };
    if final_dir.join("summary.json").is_file() {
        let text = std::fs::read_to_string(final_dir.join("summary.json"))?;
        let v: serde_json::Value = serde_json::from_str(&text)?;
        let mut t = done(v["success"].as_bool().unwrap_or(false), None);
        t.reused = true;
        return Ok(t);
    }
    match run_trial(bins, &req.config, dir, plan) {
        Ok(Some(r)) => Ok(done(r.summary.success, None)),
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

#[derive(Serialize)]
struct ModelRow {
    model: String,
    paper_name: String,
    contract: String,
    trials: usize,
    successes: usize,
    rate: f64,
    by_line: Vec<(String, usize, usize)>,
    by_inclination: Vec<(f64, usize, usize)>,
    run_errors: usize,
    paper_rate: Option<&'static str>,
}

fn rows(req: &EvalRequest, results: &[EvalTrial]) -> Vec<ModelRow> {
    req.models
        .iter()
        .map(|m| {
            let name = model_name(m);
            let mine: Vec<&EvalTrial> = results.iter().filter(|t| t.model == name).collect();
            let count = |f: &dyn Fn(&EvalTrial) -> bool| {
                let sel: Vec<&&EvalTrial> = mine.iter().filter(|t| f(t)).collect();
                (sel.iter().filter(|t| t.success).count(), sel.len())
            };
            let by_line = ["A", "B", "C"]
                .iter()
                .map(|l| {
                    let (ok, n) = count(&|t| t.condition.ends_with(&format!("line={l}")));
                    (l.to_string(), ok, n)
                })
                .filter(|(_, _, n)| *n > 0)
                .collect();
            let by_inclination = req
                .task
                .validation_conditions()
                .iter()
                .filter_map(|c| match c {
                    Condition::Drawing {
                        inclination_deg,
                        line: ReferenceLine::B,
                    } => Some(*inclination_deg),
                    _ => None,
                })
                .map(|a| {
                    let key = format!("inclination={a},");
                    let (ok, n) = count(&|t| t.condition.starts_with(&key));
                    (a, ok, n)
                })
                .collect();
            let successes = mine.iter().filter(|t| t.success).count();
            ModelRow {
                paper_name: paper_name(&name),
                paper_rate: paper_rate(req.task, &name),
                contract: m.contract.clone(),
                trials: mine.len(),
                successes,
                rate: successes as f64 / mine.len().max(1) as f64,
                by_line,
                by_inclination,
                run_errors: mine.iter().filter(|t| t.run_error.is_some()).count(),
                model: name,
            }
        })
        .collect()
}

fn write_results(req: &EvalRequest, results: &[EvalTrial], wall_s: f64) -> Result<()> {
    let rows = rows(req, results);
    let json = serde_json::json!({
        "task": req.task,
        "protocol": req.task.validation_protocol(),
        "trials_per_condition": req.trials_per_condition,
        "seed": req.seed,
        "jobs": req.jobs,
        "wall_s": wall_s,
        "trials_reused": results.iter().filter(|t| t.reused).count(),
        "models": rows,
        "trials": results,
    });
    let path = req.out.join("results.json");
    std::fs::write(&path, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let mut md = String::new();
    let reused = results.iter().filter(|t| t.reused).count();
    let timing = if reused == 0 {
        format!("{wall_s:.0} s wall with {} jobs", req.jobs)
    } else {
        format!(
            "{} trials run in {wall_s:.0} s wall with {} jobs, {reused} reused from an earlier run",
            results.len() - reused,
            req.jobs
        )
    };
    md.push_str(&format!(
        "# {} — validation success\n\n{} ({} trials per condition, lockstep, seeds {}…; {timing}).\n\n",
        req.task,
        req.task.validation_protocol(),
        req.trials_per_condition,
        req.seed,
    ));
    md.push_str("| model | line A | line B (learned) | line C | total | paper (real robot) |\n|---|---|---|---|---|---|\n");
    for r in &rows {
        let cell = |l: &str| {
            r.by_line
                .iter()
                .find(|(x, _, _)| x == l)
                .map(|(_, ok, n)| format!("{ok}/{n}"))
                .unwrap_or_else(|| "–".into())
        };
        md.push_str(&format!(
            "| {} | {} | {} | {} | **{:.1} %** ({}/{}) | {} |\n",
            r.paper_name,
            cell("A"),
            cell("B"),
            cell("C"),
            100.0 * r.rate,
            r.successes,
            r.trials,
            r.paper_rate.unwrap_or("–")
        ));
    }
    if rows.iter().any(|r| !r.by_inclination.is_empty()) {
        md.push_str(
            "\nSuccesses per ruler inclination (all lines; out of lines × trials):\n\n| model |",
        );
        let incs: Vec<f64> = rows[0].by_inclination.iter().map(|(a, _, _)| *a).collect();
        for a in &incs {
            md.push_str(&format!(" {a:.0}° |"));
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(incs.len()));
        md.push('\n');
        for r in &rows {
            md.push_str(&format!("| {} |", r.paper_name));
            for (_, ok, n) in &r.by_inclination {
                md.push_str(&format!(" {ok}/{n} |"));
            }
            md.push('\n');
        }
        md.push_str("\nLearned inclinations: 0°, 20°, 40° on line B.\n");
    }
    let errors: usize = rows.iter().map(|r| r.run_errors).sum();
    if errors > 0 {
        md.push_str(&format!(
            "\n{errors} trials ended with a refused prediction or a lost process (counted as failures; reasons in results.json).\n"
        ));
    }
    let path = req.out.join("results.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
