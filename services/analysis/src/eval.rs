//! The results of a validation sweep (`bilateral eval`): each trial's verdict read back from
//! its finished folder, the success tables in the paper's layout ([`table`]) and the picture
//! of what every model did ([`plot`]). Running the sweep is the CLI's job; everything here
//! reads what the trials left on disk.

pub mod plot;
pub mod table;

use crate::judge::Reversal;
use anyhow::{Context, Result};
use serde::Serialize;
use shared::task::Task;
use std::path::{Path, PathBuf};

/// The sweep the results belong to (what the tables' headers state).
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The task (its validation protocol).
    pub task: Task,
    /// The models, in the order given.
    pub models: Vec<SweepModel>,
    /// Trials per validation condition (the paper: 3).
    pub trials_per_condition: usize,
    /// Seed of the first trial of each model.
    pub seed: u64,
    /// Trials run at once.
    pub jobs: usize,
    /// Output folder.
    pub out: PathBuf,
}

/// One model of a sweep.
#[derive(Debug, Clone)]
pub struct SweepModel {
    /// The ONNX file.
    pub path: PathBuf,
    /// What the file's contract says (kind, training, size).
    pub contract: String,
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
    /// Erasing: the reversals the run length requires (summary.json `reversals_required`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reversals_required: Option<usize>,
    /// Writing: fraction of the ink inside the letter's outline (0 when the run failed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ink_inside_outline: Option<f64>,
    /// Writing: correct letters wherever they begin (summary.json `letters_correct_anywhere`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub letters_correct_anywhere: Option<usize>,
    /// Writing: (consecutive stroke pairs in the template's order, pairs) (summary.json
    /// `strokes_in_order`, `stroke_pairs`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stroke_order: Option<(usize, usize)>,
    /// The controller entered safe stop during the trial (a fault, not a verdict).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub safe_stop: bool,
    /// Drawing: the pen passed over the ruler's body before its first mark on the paper
    /// (summary.json `over_ruler_before_ink`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub over_ruler_before_ink: Option<bool>,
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
pub fn model_name(m: &SweepModel) -> String {
    file_stem_name(&m.path)
}

/// The sweep name of the model file at `path`: its stem, or `model`.
pub fn file_stem_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into())
}

impl EvalTrial {
    /// A trial of `task` that failed or has not been judged: no success, no reversals, no ink.
    pub fn failed(
        task: Task,
        model: &str,
        condition: String,
        seed: u64,
        dir: PathBuf,
        run_error: Option<String>,
    ) -> Self {
        EvalTrial {
            model: model.to_string(),
            condition,
            seed,
            success: false,
            run_error,
            dir,
            reused: false,
            kept_running: (task == Task::Erasing).then_some(false),
            reversals: Vec::new(),
            reversals_required: None,
            ink_inside_outline: (task == Task::Writing).then_some(0.0),
            letters_correct_anywhere: (task == Task::Writing).then_some(0),
            stroke_order: (task == Task::Writing).then_some((0, 0)),
            safe_stop: false,
            over_ruler_before_ink: None,
        }
    }

    /// Erasing, the second measure the issue asks for beside the paper's (never the headline):
    /// in the band with the start-up excused. No stop, at least the required reversals, and
    /// every reversal after [`START_UP_S`](table::START_UP_S) inside its band; the first strokes
    /// from rest may fall anywhere.
    pub fn in_band_start_up_excused(&self) -> bool {
        self.kept_running == Some(true)
            && self.reversals.len() >= self.reversals_required.unwrap_or(usize::MAX)
            && self
                .reversals
                .iter()
                .all(|r| r.in_band || r.t_s < table::START_UP_S)
    }

    /// The verdict as the finished trial in `dir` wrote it (its summary.json): a resumed sweep
    /// and a fresh one read the same file.
    pub fn judged(
        task: Task,
        model: &str,
        condition: String,
        seed: u64,
        dir: PathBuf,
        reused: bool,
    ) -> Result<Self> {
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{} is not JSON", path.display()))?;
        let mut t = Self::failed(task, model, condition, seed, dir, None);
        t.success = v["success"].as_bool().unwrap_or(false);
        t.reused = reused;
        t.safe_stop = v.get("safe_stop_s").is_some_and(|s| !s.is_null());
        if task == Task::Erasing {
            t.kept_running = Some(v["kept_running"].as_bool().unwrap_or(false));
            t.reversals = reversals_of(&v);
            t.reversals_required = v["reversals_required"].as_u64().map(|n| n as usize);
        }
        if task == Task::Writing {
            t.ink_inside_outline = Some(v["ink_inside_outline"].as_f64().unwrap_or(0.0));
            t.letters_correct_anywhere = Some(
                v["letters_correct_anywhere"]
                    .as_u64()
                    .map_or(0, |n| n as usize),
            );
            let count = |key: &str| v[key].as_u64().map_or(0, |n| n as usize);
            t.stroke_order = Some((count("strokes_in_order"), count("stroke_pairs")));
        }
        if task == Task::Drawing {
            t.over_ruler_before_ink = v["over_ruler_before_ink"].as_bool();
        }
        Ok(t)
    }
}

/// Writes the sweep's tables (`results.md`, `results.json`) and its picture into its folder.
pub fn write(sweep: &Sweep, results: &[EvalTrial], wall_s: f64) -> Result<()> {
    table::write_results(sweep, results, wall_s)?;
    plot::plot(sweep, results)?;
    Ok(())
}
