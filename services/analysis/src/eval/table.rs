//! The tables of `bilateral eval`, in the paper's layout for each task (Tables of experiments
//! 1–3), with the paper's real-robot figures beside ours: `results.md` and `results.json`.
//!
//! A model's place in a table comes from its file name, `<task>-[<group>-]<variant>.onnx`
//! (`erasing-2layers-sm2sm-ar`, `writing-40letters-s2m-wo-ar`): the variant is one of the
//! paper's five, the group what the paper varies besides (LSTM layers for erasing, training
//! letters per height for writing). Other names get a row of their own, without a paper figure.

use crate::eval::{EvalTrial, Sweep};
use anyhow::{Context, Result};
use serde::Serialize;
use shared::task::{Condition, ReferenceLine, Task};

/// Erasing: the first strokes from rest, s. Reported apart (not judged apart: the judge counts
/// every reversal): a model whose only misses are there has learned the reciprocation but not
/// the start, which random training windows rarely begin with.
pub const START_UP_S: f64 = 2.0;

/// The paper's five variants: file-name suffix and the paper's name, in the paper's order.
pub const VARIANTS: [(&str, &str); 5] = [
    ("s2s-wo-ar", "S2S-w/o-AR"),
    ("s2s-ar", "S2S-AR"),
    ("s2m-wo-ar", "S2M-w/o-AR"),
    ("sm2sm-wo-ar", "SM2SM-w/o-AR"),
    ("sm2sm-ar", "SM2SM-AR (proposed)"),
];

/// Where a model file sits in the paper's tables.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelId {
    /// Index into [`VARIANTS`]; `None` for a model outside the paper's five.
    pub variant: Option<usize>,
    /// What sits between the task and the variant in the name (`2layers`, `40letters`).
    pub group: Option<String>,
}

impl ModelId {
    /// Reads `<task>-[<group>-]<variant>`.
    pub fn of(task: Task, stem: &str) -> Self {
        let prefix = format!("{task}-");
        let rest = stem.strip_prefix(&prefix).unwrap_or(stem);
        for (i, (v, _)) in VARIANTS.iter().enumerate() {
            if rest == *v {
                return ModelId {
                    variant: Some(i),
                    group: None,
                };
            }
            if let Some(g) = rest.strip_suffix(&format!("-{v}")) {
                return ModelId {
                    variant: Some(i),
                    group: Some(g.to_string()),
                };
            }
        }
        ModelId {
            variant: None,
            group: None,
        }
    }

    /// The group's number (`2layers` → 2), what the paper's tables print.
    pub fn group_number(&self) -> Option<u32> {
        let g = self.group.as_deref()?;
        let digits: String = g.chars().take_while(char::is_ascii_digit).collect();
        digits.parse().ok()
    }

    /// The letter of a one-letter writing model (`40letters-B`, `40letters-B-long` → B),
    /// which the paper trained apart.
    pub fn letter(&self) -> Option<&str> {
        self.group
            .as_deref()?
            .split('-')
            .find(|t| matches!(*t, "A" | "B"))
    }

    fn paper_name(&self, stem: &str) -> String {
        self.variant
            .map_or_else(|| stem.to_string(), |i| VARIANTS[i].1.to_string())
    }
}

/// The paper's real-robot figures for one row (PAPER-NOTES.md, "The paper's results").
#[derive(Debug, Clone, Serialize, Default)]
pub struct PaperFigures {
    /// Success rate: drawing total over 108 trials; erasing "in the band" over 15.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub success: Option<&'static str>,
    /// Erasing: trials the robot kept running (15).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kept_running: Option<&'static str>,
    /// Writing: letter A, letter B, total (4, 4, 8 validations: 2 heights × 2 training sets).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub letters: Option<[&'static str; 3]>,
}

fn paper_figures(task: Task, id: &ModelId) -> PaperFigures {
    let Some(v) = id.variant else {
        return PaperFigures::default();
    };
    match task {
        Task::Drawing => PaperFigures {
            success: Some(["88.0 %", "93.5 %", "66.7 %", "81.0 %", "100 %"][v]),
            ..PaperFigures::default()
        },
        Task::Erasing => {
            // [variant][2 layers, 4 layers]: (in the band, kept running).
            const ERASING: [[(&str, &str); 2]; 5] = [
                [("20.0 %", "40.0 %"), ("40.0 %", "100 %")],
                [("6.67 %", "80.0 %"), ("0 %", "100 %")],
                [("93.3 %", "100 %"), ("86.7 %", "100 %")],
                [("6.67 %", "100 %"), ("93.3 %", "100 %")],
                [("93.3 %", "100 %"), ("80.0 %", "100 %")],
            ];
            let layers = match id.group_number() {
                Some(2) => 0,
                Some(4) => 1,
                _ => return PaperFigures::default(),
            };
            let (success, kept) = ERASING[v][layers];
            PaperFigures {
                success: Some(success),
                kept_running: Some(kept),
                ..PaperFigures::default()
            }
        }
        Task::Writing => PaperFigures {
            letters: Some(
                [
                    ["0/4", "0/4", "0/8"],
                    ["0/4", "0/4", "0/8"],
                    ["3/4", "3/4", "6/8"],
                    ["3/4", "4/4", "7/8"],
                    ["4/4", "4/4", "8/8"],
                ][v],
            ),
            ..PaperFigures::default()
        },
    }
}

/// One model's results.
#[derive(Debug, Serialize)]
pub struct ModelRow {
    model: String,
    paper_name: String,
    group: Option<String>,
    contract: String,
    trials: usize,
    successes: usize,
    rate: f64,
    /// (condition, successes, trials) in the protocol's order.
    by_condition: Vec<(String, usize, usize)>,
    /// Drawing: (line, successes, trials).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    by_line: Vec<(String, usize, usize)>,
    /// Drawing: (inclination, successes, trials over all lines).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    by_inclination: Vec<(f64, usize, usize)>,
    /// Erasing: trials that kept reciprocating to the end (the paper's last column).
    #[serde(skip_serializing_if = "Option::is_none")]
    kept_running: Option<usize>,
    /// Writing: mean fraction of the ink inside the letter's outline.
    #[serde(skip_serializing_if = "Option::is_none")]
    ink_inside_outline: Option<f64>,
    /// Writing: correct letters wherever they begin, over all the model's trials.
    #[serde(skip_serializing_if = "Option::is_none")]
    letters_correct_anywhere: Option<usize>,
    /// Writing: (consecutive stroke pairs in the template's order, pairs), over all the
    /// model's trials.
    #[serde(skip_serializing_if = "Option::is_none")]
    stroke_order: Option<(usize, usize)>,
    /// Drawing: (failed trials whose pen went onto the ruler before any ink, failed trials).
    #[serde(skip_serializing_if = "Option::is_none")]
    failures_onto_ruler: Option<(usize, usize)>,
    /// Erasing: trials in the band with the start-up excused ([`EvalTrial::in_band_start_up_excused`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    in_band_start_up_excused: Option<usize>,
    /// Erasing: (reversals, out of the band, out of the band after [`START_UP_S`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    reversals: Option<(usize, usize, usize)>,
    run_errors: usize,
    paper: PaperFigures,
    #[serde(skip)]
    id: ModelId,
}

fn ratio(ok: usize, n: usize) -> String {
    format!("{ok}/{n}")
}

fn percent(ok: usize, n: usize) -> String {
    format!("{:.1} %", 100.0 * ok as f64 / n.max(1) as f64)
}

/// The rows, in the paper's variant order, then by group.
pub fn rows(req: &Sweep, results: &[EvalTrial]) -> Vec<ModelRow> {
    let conditions = req.task.validation_conditions();
    let mut rows: Vec<ModelRow> = req
        .models
        .iter()
        .map(|m| {
            let name = crate::eval::model_name(m);
            let id = ModelId::of(req.task, &name);
            let mine: Vec<&EvalTrial> = results.iter().filter(|t| t.model == name).collect();
            let count = |f: &dyn Fn(&EvalTrial) -> bool| {
                let sel: Vec<&&EvalTrial> = mine.iter().filter(|t| f(t)).collect();
                (sel.iter().filter(|t| t.success).count(), sel.len())
            };
            let by_condition = conditions
                .iter()
                .map(|c| {
                    let key = c.to_string();
                    let (ok, n) = count(&|t| t.condition == key);
                    (key, ok, n)
                })
                .collect();
            let (by_line, by_inclination) = if req.task == Task::Drawing {
                drawing_breakdown(&conditions, &count)
            } else {
                (Vec::new(), Vec::new())
            };
            let successes = mine.iter().filter(|t| t.success).count();
            ModelRow {
                paper_name: id.paper_name(&name),
                paper: paper_figures(req.task, &id),
                group: id.group.clone(),
                contract: m.contract.clone(),
                trials: mine.len(),
                successes,
                rate: successes as f64 / mine.len().max(1) as f64,
                by_condition,
                by_line,
                by_inclination,
                kept_running: (req.task == Task::Erasing)
                    .then(|| mine.iter().filter(|t| t.kept_running == Some(true)).count()),
                in_band_start_up_excused: (req.task == Task::Erasing)
                    .then(|| mine.iter().filter(|t| t.in_band_start_up_excused()).count()),
                reversals: (req.task == Task::Erasing).then(|| {
                    let all = mine.iter().flat_map(|t| t.reversals.iter());
                    let out = all.clone().filter(|r| !r.in_band);
                    (
                        all.count(),
                        out.clone().count(),
                        out.filter(|r| r.t_s >= START_UP_S).count(),
                    )
                }),
                ink_inside_outline: (req.task == Task::Writing).then(|| {
                    let f: Vec<f64> = mine.iter().filter_map(|t| t.ink_inside_outline).collect();
                    f.iter().sum::<f64>() / f.len().max(1) as f64
                }),
                failures_onto_ruler: (req.task == Task::Drawing).then(|| {
                    let failed = mine.iter().filter(|t| !t.success);
                    (
                        failed
                            .clone()
                            .filter(|t| t.over_ruler_before_ink == Some(true))
                            .count(),
                        failed.count(),
                    )
                }),
                letters_correct_anywhere: (req.task == Task::Writing)
                    .then(|| mine.iter().filter_map(|t| t.letters_correct_anywhere).sum()),
                stroke_order: (req.task == Task::Writing).then(|| {
                    mine.iter()
                        .filter_map(|t| t.stroke_order)
                        .fold((0, 0), |(a, b), (k, n)| (a + k, b + n))
                }),
                run_errors: mine.iter().filter(|t| t.run_error.is_some()).count(),
                model: name,
                id,
            }
        })
        .collect();
    rows.sort_by(|a, b| {
        let key = |r: &ModelRow| (r.id.variant.unwrap_or(usize::MAX), r.id.group_number());
        key(a).cmp(&key(b)).then_with(|| a.model.cmp(&b.model))
    });
    rows
}

type Breakdown = (Vec<(String, usize, usize)>, Vec<(f64, usize, usize)>);
/// Counts (successes, trials) of a model's trials that pass a filter.
type Counter<'a> = &'a dyn Fn(&dyn Fn(&EvalTrial) -> bool) -> (usize, usize);

fn drawing_breakdown(conditions: &[Condition], count: Counter<'_>) -> Breakdown {
    let by_line = ["A", "B", "C"]
        .iter()
        .map(|l| {
            let (ok, n) = count(&|t| t.condition.ends_with(&format!("line={l}")));
            (l.to_string(), ok, n)
        })
        .filter(|(_, _, n)| *n > 0)
        .collect();
    let by_inclination = conditions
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
    (by_line, by_inclination)
}

/// Writes `results.json` and `results.md` into the sweep's folder.
pub fn write_results(req: &Sweep, results: &[EvalTrial], wall_s: f64) -> Result<()> {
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
    match req.task {
        Task::Drawing => drawing_tables(&mut md, &rows),
        Task::Erasing => erasing_table(&mut md, req.task, &rows),
        Task::Writing => writing_tables(&mut md, req.task, &rows),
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

fn drawing_tables(md: &mut String, rows: &[ModelRow]) {
    md.push_str("| model | line A | line B (learned) | line C | total | paper (real robot) |\n|---|---|---|---|---|---|\n");
    for r in rows {
        let cell = |l: &str| {
            r.by_line
                .iter()
                .find(|(x, _, _)| x == l)
                .map(|(_, ok, n)| ratio(*ok, *n))
                .unwrap_or_else(|| "–".into())
        };
        md.push_str(&format!(
            "| {} | {} | {} | {} | **{}** ({}) | {} |\n",
            r.paper_name,
            cell("A"),
            cell("B"),
            cell("C"),
            percent(r.successes, r.trials),
            ratio(r.successes, r.trials),
            r.paper.success.unwrap_or("–")
        ));
    }
    if let Some(first) = rows.iter().find(|r| !r.by_inclination.is_empty()) {
        md.push_str(
            "\nSuccesses per ruler inclination (all lines; out of lines × trials):\n\n| model |",
        );
        for (a, _, _) in &first.by_inclination {
            md.push_str(&format!(" {a:.0}° |"));
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(first.by_inclination.len()));
        md.push('\n');
        for r in rows {
            md.push_str(&format!("| {} |", r.paper_name));
            for (_, ok, n) in &r.by_inclination {
                md.push_str(&format!(" {ok}/{n} |"));
            }
            md.push('\n');
        }
        md.push_str("\nLearned inclinations: 0°, 20°, 40° on line B.\n");
    }
    let onto: Vec<String> = rows
        .iter()
        .filter_map(|r| {
            let (onto, failed) = r.failures_onto_ruler?;
            (failed > 0).then(|| format!("{} {onto} of {failed}", r.paper_name))
        })
        .collect();
    if !onto.is_empty() {
        md.push_str(&format!(
            "\nFailures in which the pen passed over the ruler before its first mark on the paper (it started within a few mm of the edge and went onto the ruler rather than down beside it; summary.json `over_ruler_before_ink`): {}.\n",
            onto.join(", ")
        ));
    }
}

/// A validation condition's column title: `35 mm*` (* learned), `A 55 mm`.
fn column_title(task: Task, condition: &str) -> String {
    let learned = task
        .demonstration_conditions()
        .iter()
        .any(|c| c.to_string() == condition);
    let mut height = None;
    let mut letter = None;
    for kv in condition.split(',') {
        match kv.split_once('=') {
            Some(("height", v)) => height = Some(v),
            Some(("letter", v)) => letter = Some(v),
            _ => {}
        }
    }
    let star = if learned { "*" } else { "" };
    match (letter, height) {
        (Some(l), Some(h)) => format!("{l} {h} mm{star}"),
        (None, Some(h)) => format!("{h} mm{star}"),
        _ => condition.to_string(),
    }
}

/// The protocol's condition columns of a table header: ` 35 mm* | 45 mm |…`.
fn condition_titles(task: Task, first: &ModelRow) -> String {
    first
        .by_condition
        .iter()
        .map(|(c, _, _)| format!(" {} |", column_title(task, c)))
        .collect()
}

/// A row's start: the variant, its group's number (layers, letters) and one cell per condition.
fn row_start(r: &ModelRow) -> String {
    let mut group =
        r.id.group_number()
            .map_or_else(|| "–".into(), |n| n.to_string());
    if let Some(letter) = r.id.letter() {
        group.push_str(&format!(", letter {letter}"));
    }
    let mut cells = format!("| {} | {group} |", r.paper_name);
    for (_, ok, n) in &r.by_condition {
        cells.push_str(&format!(" {} |", ratio(*ok, *n)));
    }
    cells
}

fn erasing_table(md: &mut String, task: Task, rows: &[ModelRow]) {
    let Some(first) = rows.first() else { return };
    md.push_str("| model | LSTM layers |");
    md.push_str(&condition_titles(task, first));
    md.push_str(" in the band | paper (real robot) | kept running | paper (real robot) | reversals out of the band (after 2 s) | in the band, start-up excused |\n|---|---|");
    md.push_str(&"---|".repeat(first.by_condition.len() + 6));
    md.push('\n');
    for r in rows {
        md.push_str(&row_start(r));
        let kept = r.kept_running.unwrap_or(0);
        let (all, out, late) = r.reversals.unwrap_or((0, 0, 0));
        let excused = r.in_band_start_up_excused.unwrap_or(0);
        md.push_str(&format!(
            " **{}** ({}) | {} | {} ({}) | {} | {out}/{all} ({late}) | {} ({}) |\n",
            percent(r.successes, r.trials),
            ratio(r.successes, r.trials),
            r.paper.success.unwrap_or("–"),
            percent(kept, r.trials),
            ratio(kept, r.trials),
            r.paper.kept_running.unwrap_or("–"),
            percent(excused, r.trials),
            ratio(excused, r.trials),
        ));
    }
    md.push_str("\n*: learned height. In the band: every reversal inside the success band and no stop; kept running: no stop, wherever the reversals fell. Reversals out of the band: of all the model's reversals; in brackets those after the first 2 s (the start from rest). In the band, start-up excused (a second measure, not the paper's): no stop, the required reversals, and every reversal after the first 2 s inside its band.\n");
}

fn writing_tables(md: &mut String, task: Task, rows: &[ModelRow]) {
    let Some(first) = rows.first() else { return };
    // The paper's layout: one row per variant, its letters over both training sets and heights.
    md.push_str("| model | letter A | letter B | total | paper A | paper B | paper total |\n|---|---|---|---|---|---|---|\n");
    let mut variants: Vec<&str> = Vec::new();
    for r in rows {
        if !variants.contains(&r.paper_name.as_str()) {
            variants.push(&r.paper_name);
        }
    }
    for variant in &variants {
        let mine: Vec<&ModelRow> = rows.iter().filter(|r| r.paper_name == *variant).collect();
        let letter = |l: &str| {
            mine.iter()
                .flat_map(|r| r.by_condition.iter())
                .filter(|(c, _, _)| c.ends_with(&format!("letter={l}")))
                .fold((0, 0), |(a, b), (_, ok, n)| (a + ok, b + n))
        };
        let (a, b) = (letter("A"), letter("B"));
        let paper = mine[0].paper.letters.unwrap_or(["–"; 3]);
        md.push_str(&format!(
            "| {} | {} | {} | **{}** ({}) | {} | {} | {} |\n",
            mine[0].paper_name,
            ratio(a.0, a.1),
            ratio(b.0, b.1),
            percent(a.0 + b.0, a.1 + b.1),
            ratio(a.0 + b.0, a.1 + b.1),
            paper[0],
            paper[1],
            paper[2]
        ));
    }
    md.push_str("\nEach model on its own (letters per height and letter it was trained on):\n\n| model | training letters |");
    md.push_str(&condition_titles(task, first));
    md.push_str(" total | ink inside the outline | correct letters, anywhere | stroke order kept |\n|---|---|");
    md.push_str(&"---|".repeat(first.by_condition.len() + 4));
    md.push('\n');
    for r in rows {
        md.push_str(&row_start(r));
        md.push_str(&format!(
            " **{}** ({}) | {:.0} % | {} | {} |\n",
            percent(r.successes, r.trials),
            ratio(r.successes, r.trials),
            100.0 * r.ink_inside_outline.unwrap_or(0.0),
            r.letters_correct_anywhere.unwrap_or(0),
            r.stroke_order.map_or("–".to_string(), |(k, n)| ratio(k, n))
        ));
    }
    md.push_str("\nThe paper validated once per height and training set (4 per letter); here every cell has `--trials` runs. Ink inside the outline: the mean over the model's trials of the fraction of ink within the outline's 4 mm of the letter's template, whatever the stroke order. Correct letters, anywhere: over all the model's trials, the letters that pass every stroke check wherever they begin, the strokes re-synchronised after a wrong one. Stroke order kept: of all consecutive pairs of strokes, those whose second stroke is the one that follows the first in the template (each stroke read as the template stroke whose shape it follows best; the demonstrations keep every pair). None of these is part of the verdict; they say how near a failed letter came.\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_place_models_in_the_paper_tables() {
        let id = ModelId::of(Task::Erasing, "erasing-4layers-sm2sm-ar");
        assert_eq!(id.variant, Some(4));
        assert_eq!(id.group_number(), Some(4));
        let id = ModelId::of(Task::Writing, "writing-40letters-s2s-ar");
        assert_eq!(id.variant, Some(1));
        assert_eq!(id.group_number(), Some(40));
        let id = ModelId::of(Task::Writing, "writing-4letters-B-sm2sm-ar");
        assert_eq!(
            (id.variant, id.group_number(), id.letter()),
            (Some(4), Some(4), Some("B"))
        );
        assert_eq!(
            ModelId::of(Task::Erasing, "erasing-4layers-s2m-wo-ar").letter(),
            None
        );
        let id = ModelId::of(Task::Drawing, "drawing-s2s-wo-ar");
        assert_eq!((id.variant, id.group), (Some(0), None));
        // "s2s-ar" must not be read out of "sm2sm-ar".
        assert_eq!(
            ModelId::of(Task::Drawing, "drawing-sm2sm-ar").variant,
            Some(4)
        );
        assert_eq!(ModelId::of(Task::Drawing, "hold").variant, None);
        assert_eq!(
            paper_figures(
                Task::Erasing,
                &ModelId::of(Task::Erasing, "erasing-2layers-s2s-wo-ar")
            )
            .kept_running,
            Some("40.0 %")
        );
    }

    fn request(task: Task, models: &[&str]) -> Sweep {
        Sweep {
            task,
            models: models
                .iter()
                .map(|m| crate::eval::SweepModel {
                    path: format!("/models/{m}.onnx").into(),
                    contract: String::new(),
                })
                .collect(),
            trials_per_condition: 1,
            seed: 1,
            jobs: 1,
            out: "/nowhere".into(),
        }
    }

    fn trial(model: &str, condition: &str, success: bool) -> EvalTrial {
        EvalTrial {
            model: model.into(),
            condition: condition.into(),
            seed: 1,
            success,
            run_error: None,
            dir: "/nowhere".into(),
            reused: false,
            kept_running: None,
            reversals: Vec::new(),
            reversals_required: None,
            ink_inside_outline: None,
            letters_correct_anywhere: None,
            stroke_order: None,
            safe_stop: false,
            over_ruler_before_ink: None,
        }
    }

    #[test]
    fn erasing_rows_count_misses_after_the_start_up_apart() {
        use crate::eval::ReversalPoint;
        let name = "erasing-2layers-sm2sm-ar";
        let req = request(Task::Erasing, &[name]);
        let point = |t_s, in_band| ReversalPoint {
            t_s,
            x_m: 0.035,
            in_band,
        };
        let mut a = trial(name, "height=35", false);
        a.kept_running = Some(true);
        a.reversals = vec![point(0.8, false), point(1.4, true), point(3.0, false)];
        a.reversals_required = Some(3);
        let mut b = trial(name, "height=45", true);
        b.kept_running = Some(true);
        b.reversals = vec![point(0.9, true)];
        b.reversals_required = Some(1);
        // Out of the band only at the start from rest: excused.
        let mut c = trial(name, "height=55", false);
        c.kept_running = Some(true);
        c.reversals = vec![point(0.7, false), point(2.5, true), point(4.0, true)];
        c.reversals_required = Some(3);
        let rows = rows(&req, &[a, b, c]);
        assert_eq!(rows[0].reversals, Some((7, 3, 1)));
        assert_eq!(rows[0].kept_running, Some(3));
        assert_eq!(
            rows[0].in_band_start_up_excused,
            Some(2),
            "b and c, not a (out at 3 s)"
        );
        assert_eq!(rows[0].paper.success, Some("93.3 %"));
        let mut md = String::new();
        erasing_table(&mut md, Task::Erasing, &rows);
        assert!(md.contains("| SM2SM-AR (proposed) | 2 | 0/1 | 1/1 | 0/1 | 0/0 | 0/0 | **33.3 %** (1/3) | 93.3 % | 100.0 % (3/3) | 100 % | 3/7 (1) | 66.7 % (2/3) |"), "{md}");
    }

    #[test]
    fn drawing_rows_count_the_failures_that_went_onto_the_ruler() {
        let name = "drawing-sm2sm-ar";
        let req = request(Task::Drawing, &[name]);
        let mut onto = trial(name, "inclination=80,line=B", false);
        onto.over_ruler_before_ink = Some(true);
        let mut short = trial(name, "inclination=10,line=C", false);
        short.over_ruler_before_ink = Some(false);
        let mut ok = trial(name, "inclination=20,line=B", true);
        ok.over_ruler_before_ink = Some(true); // a success is not counted, wherever it went
        let rows = rows(&req, &[onto, short, ok]);
        assert_eq!(rows[0].failures_onto_ruler, Some((1, 2)));
        let mut md = String::new();
        drawing_tables(&mut md, &rows);
        assert!(
            md.contains("before its first mark on the paper")
                && md.contains("SM2SM-AR (proposed) 1 of 2"),
            "{md}"
        );
    }

    #[test]
    fn writing_pools_both_training_sets_per_letter_as_the_paper() {
        let (four, forty) = ("writing-4letters-sm2sm-ar", "writing-40letters-sm2sm-ar");
        let req = request(Task::Writing, &[forty, four]);
        let results = [
            trial(four, "height=55,letter=A", true),
            trial(four, "height=65,letter=A", false),
            trial(forty, "height=55,letter=A", true),
            trial(forty, "height=65,letter=B", true),
        ];
        let rows = rows(&req, &results);
        // Sorted by training-set size within the variant.
        assert_eq!(rows[0].model, four);
        let mut md = String::new();
        writing_tables(&mut md, Task::Writing, &rows);
        assert!(
            md.contains("| SM2SM-AR (proposed) | 2/3 | 1/1 | **75.0 %** (3/4) | 4/4 | 4/4 | 8/8 |"),
            "{md}"
        );
        assert!(
            md.contains("| SM2SM-AR (proposed) | 4 | 1/1 | 0/0 | 0/1 | 0/0 | **50.0 %** (1/2) |"),
            "{md}"
        );
    }

    #[test]
    fn columns_mark_the_learned_conditions() {
        assert_eq!(column_title(Task::Erasing, "height=35"), "35 mm*");
        assert_eq!(column_title(Task::Erasing, "height=45"), "45 mm");
        assert_eq!(
            column_title(Task::Writing, "height=55,letter=B"),
            "B 55 mm*"
        );
        assert_eq!(column_title(Task::Writing, "height=65,letter=A"), "A 65 mm");
    }
}
