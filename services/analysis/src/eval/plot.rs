//! The pictures of a sweep, one per task, green where the judge passed a trial, red where not:
//! - drawing, `lines.png`: one row per model, one column per reference line, every trial's ink
//!   over the paper seen from above, with every validation ruler edge drawn thin, so a person
//!   sees at a glance which inclinations a model follows and where it loses the ruler;
//! - erasing, `reversals.png`: one panel per model (rows: variants, columns: LSTM layers),
//!   every trial's reversals (time, tip x) against the success band, joined in time order so a
//!   stop shows as a flat end;
//! - writing, `letters.png`: one row per model, one column per letter, every trial's ink over
//!   the letter's outline (the template strokes ± the outline half-width).

use crate::eval::table::ModelId;
use crate::eval::{model_name, EvalTrial, Sweep};
use crate::judge::RULER_BEFORE_PIVOT_M;
use crate::plot::{register_font, FONT};
use dataset::{read_npy, TraceRecord};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use shared::task::geometry::{self, Ruler};
use shared::task::{Condition, Letter, ReferenceLine, Task};
use std::path::Path;

const GOOD: RGBColor = RGBColor(20, 140, 40);
const BAD: RGBColor = RGBColor(200, 30, 30);
const EDGE: RGBColor = RGBColor(190, 170, 130);
const PANEL_PX: (u32, u32) = (520, 420);

fn err(path: &Path, e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("cannot draw {}: {e}", path.display())
}

const BAND: RGBColor = RGBColor(205, 235, 205);
const OUTLINE: RGBColor = RGBColor(235, 225, 200);

type Panel<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One panel of a sweep picture: its caption, axes and labels, no grid.
fn panel<'a, 'b>(
    path: &Path,
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    caption: String,
    x: (std::ops::Range<f64>, &str),
    y: (std::ops::Range<f64>, &str),
) -> anyhow::Result<Panel<'a, 'b>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 16))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(40)
        .build_cartesian_2d(x.0, y.0)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x.1)
        .y_desc(y.1)
        .label_style((FONT, 12))
        .draw()
        .map_err(|e| err(path, e))?;
    Ok(chart)
}

/// A trial's ink (every `step`-th mark of its trace.npy), green where the judge passed it;
/// a trial without a trace (a run that failed before writing one) draws nothing.
fn draw_ink(
    chart: &mut Panel<'_, '_>,
    path: &Path,
    t: &EvalTrial,
    step: usize,
    opacity: f64,
) -> anyhow::Result<()> {
    let Ok(marks) = read_npy::<TraceRecord>(t.dir.join("trace.npy")) else {
        return Ok(());
    };
    let colour = if t.success { GOOD } else { BAD }.mix(opacity);
    chart
        .draw_series(
            marks
                .iter()
                .step_by(step)
                .map(|k| Circle::new((k.x_m * 1e3, k.y_m * 1e3), 1, colour.filled())),
        )
        .map_err(|e| err(path, e))?;
    Ok(())
}

/// The file name of a task's picture.
pub fn picture_name(task: Task) -> &'static str {
    match task {
        Task::Drawing => "lines.png",
        Task::Erasing => "reversals.png",
        Task::Writing => "letters.png",
    }
}

/// Draws the task's picture into the sweep's folder; returns its path (none without models).
pub fn plot(req: &Sweep, results: &[EvalTrial]) -> anyhow::Result<Option<std::path::PathBuf>> {
    if req.models.is_empty() {
        return Ok(None);
    }
    register_font()?;
    let path = req.out.join(picture_name(req.task));
    match req.task {
        Task::Drawing => plot_drawing_lines(&path, req, results)?,
        Task::Erasing => plot_erasing_reversals(&path, req, results)?,
        Task::Writing => plot_writing_letters(&path, req, results)?,
    }
    Ok(Some(path))
}

/// Draws the sweep's ink per model and reference line.
fn plot_drawing_lines(path: &Path, req: &Sweep, results: &[EvalTrial]) -> anyhow::Result<()> {
    let lines = [ReferenceLine::A, ReferenceLine::B, ReferenceLine::C];
    let rows = req.models.len() as u32;
    let root = BitMapBackend::new(path, (PANEL_PX.0 * 3, PANEL_PX.1 * rows)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let panels = root.split_evenly((req.models.len(), 3));
    let conditions = req.task.validation_conditions();
    for (m, model) in req.models.iter().enumerate() {
        let name = model_name(model);
        for (l, line) in lines.iter().enumerate() {
            let area = &panels[m * 3 + l];
            let mine: Vec<&EvalTrial> = results
                .iter()
                .filter(|t| t.model == name && t.condition.ends_with(&format!("line={line:?}")))
                .collect();
            let ok = mine.iter().filter(|t| t.success).count();
            let mut chart = panel(
                path,
                area,
                format!("{name}, line {line:?}: {ok}/{}", mine.len()),
                (-70.0..90.0, "x [mm]"),
                (100.0..260.0, "y [mm]"),
            )?;
            for c in &conditions {
                if let Condition::Drawing {
                    inclination_deg,
                    line: cl,
                } = *c
                {
                    if cl != *line {
                        continue;
                    }
                    let r = Ruler::new(inclination_deg, cl);
                    let at = |a: f64| {
                        let p = r.pivot_m + r.direction * a;
                        (p.x * 1e3, p.y * 1e3)
                    };
                    let edge = [
                        at(-RULER_BEFORE_PIVOT_M),
                        at(geometry::RULER_LENGTH_M - RULER_BEFORE_PIVOT_M),
                    ];
                    chart
                        .draw_series(LineSeries::new(edge, EDGE.stroke_width(1)))
                        .map_err(|e| err(path, e))?;
                }
            }
            for t in &mine {
                draw_ink(&mut chart, path, t, 4, 1.0)?;
            }
        }
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// Panels of the erasing picture: (model, row, column); rows are the paper's variants (in its
/// order), columns the groups (LSTM layers), each other model a row of its own.
fn erasing_grid(req: &Sweep) -> (usize, usize, Vec<(String, usize, usize)>) {
    let ids: Vec<(String, ModelId)> = req
        .models
        .iter()
        .map(|m| {
            let name = model_name(m);
            let id = ModelId::of(req.task, &name);
            (name, id)
        })
        .collect();
    // A model without a group (a name outside the paper's scheme) sits in the first column.
    let mut groups: Vec<u32> = ids.iter().filter_map(|(_, id)| id.group_number()).collect();
    groups.sort();
    groups.dedup();
    let mut row_keys: Vec<(usize, String)> = ids
        .iter()
        .map(|(name, id)| match id.variant {
            Some(v) => (v, String::new()),
            None => (usize::MAX, name.clone()),
        })
        .collect();
    row_keys.sort();
    row_keys.dedup();
    let cells = ids
        .iter()
        .map(|(name, id)| {
            let key = match id.variant {
                Some(v) => (v, String::new()),
                None => (usize::MAX, name.clone()),
            };
            let row = row_keys.iter().position(|k| *k == key).unwrap_or(0);
            let col = id
                .group_number()
                .and_then(|n| groups.iter().position(|g| *g == n))
                .unwrap_or(0);
            (name.clone(), row, col)
        })
        .collect();
    (row_keys.len(), groups.len().max(1), cells)
}

fn plot_erasing_reversals(path: &Path, req: &Sweep, results: &[EvalTrial]) -> anyhow::Result<()> {
    let (rows, cols, cells) = erasing_grid(req);
    let root = BitMapBackend::new(path, (PANEL_PX.0 * cols as u32, PANEL_PX.1 * rows as u32))
        .into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let panels = root.split_evenly((rows, cols));
    let duration_s = req.task.validation_duration_s();
    let [lo, hi] = geometry::ERASING_REVERSAL_BAND_M;
    for (name, row, col) in cells {
        let area = &panels[row * cols + col];
        let mine: Vec<&EvalTrial> = results.iter().filter(|t| t.model == name).collect();
        let ok = mine.iter().filter(|t| t.success).count();
        let kept = mine.iter().filter(|t| t.kept_running == Some(true)).count();
        let mut chart = panel(
            path,
            area,
            format!("{name}: {ok}/{} in band, {kept} kept running", mine.len()),
            (0.0..duration_s, "t [s]"),
            (-90.0..90.0, "reversal tip x [mm]"),
        )?;
        for band in [[lo, hi], [-hi, -lo]] {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(0.0, band[0] * 1e3), (duration_s, band[1] * 1e3)],
                    BAND.filled(),
                )))
                .map_err(|e| err(path, e))?;
        }
        for t in &mine {
            let colour = if t.success { GOOD } else { BAD };
            chart
                .draw_series(LineSeries::new(
                    t.reversals.iter().map(|r| (r.t_s, r.x_m * 1e3)),
                    colour.mix(0.35).stroke_width(1),
                ))
                .map_err(|e| err(path, e))?;
            chart
                .draw_series(t.reversals.iter().map(|r| {
                    let c = if r.in_band { GOOD } else { BAD };
                    Circle::new((r.t_s, r.x_m * 1e3), 2, c.filled())
                }))
                .map_err(|e| err(path, e))?;
        }
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

fn plot_writing_letters(path: &Path, req: &Sweep, results: &[EvalTrial]) -> anyhow::Result<()> {
    let letters = [Letter::A, Letter::B];
    let mut names: Vec<(Option<usize>, Option<u32>, String)> = req
        .models
        .iter()
        .map(|m| {
            let name = model_name(m);
            let id = ModelId::of(req.task, &name);
            (id.variant, id.group_number(), name)
        })
        .collect();
    names.sort();
    let rows = names.len();
    let side = PANEL_PX.1;
    let root = BitMapBackend::new(path, (side * 2, side * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let panels = root.split_evenly((rows, 2));
    let [cx, cy] = geometry::WRITING_CENTRE_M.map(|v| v * 1e3);
    let half_mm = 25.0;
    for (m, (_, _, name)) in names.iter().enumerate() {
        for (l, letter) in letters.iter().enumerate() {
            let area = &panels[m * 2 + l];
            let key = format!("letter={letter:?}");
            let mine: Vec<&EvalTrial> = results
                .iter()
                .filter(|t| t.model == *name && t.condition.ends_with(&key))
                .collect();
            let ok = mine.iter().filter(|t| t.success).count();
            let mut chart = panel(
                path,
                area,
                format!("{name}, {letter:?}: {ok}/{}", mine.len()),
                (cx - half_mm..cx + half_mm, "x [mm]"),
                (cy - half_mm..cy + half_mm, "y [mm]"),
            )?;
            let px_per_mm = chart.plotting_area().dim_in_pixel().0 as f64 / (2.0 * half_mm);
            let outline_px =
                (2.0 * geometry::LETTER_OUTLINE_HALF_WIDTH_M * 1e3 * px_per_mm).round() as u32;
            for stroke in geometry::letter_strokes(*letter) {
                chart
                    .draw_series(LineSeries::new(
                        stroke.iter().map(|p| (p.x * 1e3, p.y * 1e3)),
                        OUTLINE.stroke_width(outline_px.max(1)),
                    ))
                    .map_err(|e| err(path, e))?;
            }
            for t in &mine {
                draw_ink(&mut chart, path, t, 3, 0.6)?;
            }
        }
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}
