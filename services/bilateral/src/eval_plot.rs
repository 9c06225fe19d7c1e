//! `lines.png` of a drawing sweep: one row per model, one column per reference line, every
//! trial's ink over the paper seen from above — green where the judge passed it, red where
//! not — with every validation ruler edge drawn thin, so a person sees at a glance which
//! inclinations a model follows and where it loses the ruler.

use crate::eval::{EvalRequest, EvalTrial};
use crate::plot::{register_font, FONT};
use plotters::prelude::*;
use shared::dataset::{read_npy, TraceRecord};
use shared::task::geometry::{self, Ruler};
use shared::task::judge::RULER_BEFORE_PIVOT_M;
use shared::task::{Condition, ReferenceLine, Task};
use std::path::Path;

const GOOD: RGBColor = RGBColor(20, 140, 40);
const BAD: RGBColor = RGBColor(200, 30, 30);
const EDGE: RGBColor = RGBColor(190, 170, 130);
const PANEL_PX: (u32, u32) = (520, 420);

fn err(path: &Path, e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("cannot draw {}: {e}", path.display())
}

/// Draws the sweep's ink per model and reference line (drawing only; other tasks: nothing).
pub fn plot_drawing_lines(
    path: &Path,
    req: &EvalRequest,
    results: &[EvalTrial],
) -> anyhow::Result<()> {
    if req.task != Task::Drawing || req.models.is_empty() {
        return Ok(());
    }
    register_font()?;
    let lines = [ReferenceLine::A, ReferenceLine::B, ReferenceLine::C];
    let rows = req.models.len() as u32;
    let root = BitMapBackend::new(path, (PANEL_PX.0 * 3, PANEL_PX.1 * rows)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let panels = root.split_evenly((req.models.len(), 3));
    let conditions = req.task.validation_conditions();
    for (m, model) in req.models.iter().enumerate() {
        let name = model
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for (l, line) in lines.iter().enumerate() {
            let area = &panels[m * 3 + l];
            let mine: Vec<&EvalTrial> = results
                .iter()
                .filter(|t| t.model == name && t.condition.ends_with(&format!("line={line:?}")))
                .collect();
            let ok = mine.iter().filter(|t| t.success).count();
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{name}, line {line:?}: {ok}/{}", mine.len()),
                    (FONT, 17),
                )
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(40)
                .build_cartesian_2d(-70.0f64..90.0, 100.0f64..260.0)
                .map_err(|e| err(path, e))?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("x [mm]")
                .y_desc("y [mm]")
                .label_style((FONT, 12))
                .draw()
                .map_err(|e| err(path, e))?;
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
                let Ok(marks) = read_npy::<TraceRecord>(t.dir.join("trace.npy")) else {
                    continue;
                };
                let colour = if t.success { GOOD } else { BAD };
                chart
                    .draw_series(
                        marks
                            .iter()
                            .step_by(4)
                            .map(|k| Circle::new((k.x_m * 1e3, k.y_m * 1e3), 1, colour.filled())),
                    )
                    .map_err(|e| err(path, e))?;
            }
        }
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}
