//! The left panel: the paper seen from above (x right, y away from the base, mm) at equal
//! scale, with the slave tip path (and the master's, in a demonstration), the ink and what the
//! judge measures against.

use super::clip::{self, View};
use super::{font, padded_range, Area, DrawResult, INK};
use crate::judge::{ERASER_HALF_X_M, ERASER_HALF_Y_M, RULER_BAND_M, RULER_BEFORE_PIVOT_M};
use crate::summary::{TaskMeasure, TrialSummary};
use dataset::{SampleRecord, TraceRecord};
use plotters::prelude::*;
use shared::kinematics::TouchKinematics;
use shared::task::geometry::{self, Ruler};
use shared::task::Condition;

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Legend {
    Line(RGBColor, u32),
    Fill(RGBColor),
    Cross,
}

const PATH: RGBColor = RGBColor(150, 150, 150);
const RULER_FILL: RGBColor = RGBColor(236, 214, 160);
const RULER_EDGE: RGBColor = RGBColor(120, 80, 20);
const BAND: RGBColor = RGBColor(120, 200, 120);
const LINE: RGBColor = RGBColor(40, 40, 40);
/// [`BAND`] at 30 % over white, for the legend.
const BAND_LIGHT: RGBColor = RGBColor(214, 238, 214);
const OUTLINE: RGBColor = RGBColor(205, 236, 205);
const ERASER_FILL: RGBColor = RGBColor(190, 210, 245);
const GOOD: RGBColor = RGBColor(20, 140, 40);
const BAD: RGBColor = RGBColor(200, 30, 30);

/// Margins of the panel, px (label areas included), to size the plot at equal scale.
const MARGIN_PX: u32 = 12;
const CAPTION_PX: u32 = 34;
const X_LABEL_PX: u32 = 44;
const Y_LABEL_PX: u32 = 60;

fn mm(p: (f64, f64)) -> (f64, f64) {
    (p.0 * 1e3, p.1 * 1e3)
}

/// Slave tip in the paper plane: the simulator's ground truth, or forward kinematics of θs
/// where that is missing (hardware), m.
fn slave_xy(r: &SampleRecord) -> (f64, f64) {
    if r.tip_s_x.is_finite() && r.tip_s_y.is_finite() {
        (r.tip_s_x, r.tip_s_y)
    } else {
        let p = TouchKinematics::TOUCH.forward(&r.theta_s());
        (p.x, p.y)
    }
}

/// Points (m) the view must contain for the task's geometry.
fn geometry_extent(c: &Condition) -> Vec<(f64, f64)> {
    match *c {
        Condition::Drawing {
            inclination_deg,
            line,
        } => {
            let r = Ruler::new(inclination_deg, line);
            // The drawn part of the ruler (the first 9 cm around the pivot) and its start.
            let s = geometry::drawing_start_m();
            let mut v: Vec<(f64, f64)> = [(-0.01, 0.0), (0.08, 0.0), (-0.01, 0.03), (0.08, 0.03)]
                .iter()
                .map(|&(a, b)| {
                    let p = r.pivot_m + r.direction * a + r.normal * b;
                    (p.x, p.y)
                })
                .collect();
            v.push((s.x, s.y));
            v
        }
        Condition::Erasing { .. } => {
            let (b, y) = (
                geometry::ERASING_REVERSAL_BAND_M[1],
                geometry::ERASING_LINE_Y_M,
            );
            vec![(-b - 0.005, y - 0.02), (b + 0.005, y + 0.02)]
        }
        Condition::Writing { .. } => {
            let [cx, cy] = geometry::WRITING_CENTRE_M;
            let (w, h) = (geometry::LETTER_WIDTH_M, geometry::LETTER_HEIGHT_M);
            vec![(cx - w, cy - h * 0.85), (cx + w, cy + h * 0.85)]
        }
    }
}

/// Draws the panel.
pub(super) fn draw(
    area: &Area,
    samples: &[SampleRecord],
    marks: &[TraceRecord],
    condition: &Condition,
    summary: &TrialSummary,
) -> DrawResult {
    let path: Vec<(f64, f64)> = samples.iter().map(|r| mm(slave_xy(r))).collect();
    let ink_pts = marks.iter().map(|m| mm((m.x_m, m.y_m)));
    let extent: Vec<(f64, f64)> = geometry_extent(condition).into_iter().map(mm).collect();
    // The view: the geometry plus the ink (the free-air path may leave it).
    let all = || extent.iter().copied().chain(ink_pts.clone());
    let (mut x0, mut x1) = padded_range(all().map(|p| p.0), 10.0);
    let (mut y0, mut y1) = padded_range(all().map(|p| p.1), 10.0);
    // Equal scale: widen the shorter side to the plot's aspect ratio.
    let (w, h) = area.dim_in_pixel();
    let plot_w = w.saturating_sub(2 * MARGIN_PX + Y_LABEL_PX).max(1) as f64;
    let plot_h = h
        .saturating_sub(2 * MARGIN_PX + CAPTION_PX + X_LABEL_PX)
        .max(1) as f64;
    let mm_per_px = ((x1 - x0) / plot_w).max((y1 - y0) / plot_h);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (x0, x1) = (cx - mm_per_px * plot_w / 2.0, cx + mm_per_px * plot_w / 2.0);
    (y0, y1) = (cy - mm_per_px * plot_h / 2.0, cy + mm_per_px * plot_h / 2.0);
    let px = |len_mm: f64| (len_mm / mm_per_px).round().max(1.0) as u32;

    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN_PX)
        .caption("tool on the paper (seen from above)", font(22.0))
        .x_label_area_size(X_LABEL_PX)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .label_style(font(14.0))
        .axis_desc_style(font(15.0))
        .x_desc("x [mm]")
        .y_desc("y [mm]")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;

    let view: View = (x0, x1, y0, y1);
    let mut legend: Vec<(&str, Legend)> = Vec::new();
    // Every shape is clipped to the view first (see `clip`).
    macro_rules! line {
        ($pts:expr, $style:expr) => {
            for piece in clip::polyline(&$pts, view) {
                chart.draw_series(std::iter::once(PathElement::new(piece, $style)))?;
            }
        };
    }
    macro_rules! dashed {
        ($pts:expr, $style:expr) => {
            for piece in clip::polyline(&$pts, view) {
                chart.draw_series(DashedLineSeries::new(piece, 6, 4, $style))?;
            }
        };
    }

    match *condition {
        Condition::Drawing {
            inclination_deg,
            line,
        } => {
            let r = Ruler::new(inclination_deg, line);
            let at = |a: f64, b: f64| {
                let p = r.pivot_m + r.direction * a + r.normal * b;
                mm((p.x, p.y))
            };
            let (a0, a1, w) = (
                -RULER_BEFORE_PIVOT_M,
                geometry::RULER_LENGTH_M - RULER_BEFORE_PIVOT_M,
                geometry::RULER_WIDTH_M,
            );
            let body = clip::polygon(&[at(a0, 0.0), at(a1, 0.0), at(a1, w), at(a0, w)], view);
            if body.len() >= 3 {
                chart.draw_series(std::iter::once(Polygon::new(body, RULER_FILL.filled())))?;
            }
            line!([at(a0, 0.0), at(a1, 0.0)], RULER_EDGE.stroke_width(2));
            dashed!(
                [at(a0, -RULER_BAND_M), at(a1, -RULER_BAND_M)],
                BAND.stroke_width(2)
            );
            legend.push(("ruler", Legend::Fill(RULER_FILL)));
            legend.push(("judge band (3 mm)", Legend::Line(BAND, 2)));
            // Pivot and the 5 cm mark the line must reach.
            for (a, text) in [(0.0, "pivot"), (geometry::DRAWING_SUCCESS_LENGTH_M, "5 cm")] {
                line!([at(a, -0.006), at(a, 0.004)], RULER_EDGE.stroke_width(2));
                let style = font(16.0).color(&RULER_EDGE);
                chart.draw_series(std::iter::once(Text::new(text, at(a, 0.006), style)))?;
            }
        }
        Condition::Erasing { .. } => {
            let y = geometry::ERASING_LINE_Y_M * 1e3;
            let [b0, b1] = geometry::ERASING_REVERSAL_BAND_M.map(|v| v * 1e3);
            for (lo, hi) in [(b0, b1), (-b1, -b0)] {
                let rect = [
                    (lo, y - 15.0),
                    (hi, y - 15.0),
                    (hi, y + 15.0),
                    (lo, y + 15.0),
                ];
                let band = clip::polygon(&rect, view);
                chart.draw_series(std::iter::once(Polygon::new(band, BAND.mix(0.3).filled())))?;
            }
            let [l0, l1] = geometry::ERASING_LINE_X_M.map(|v| v * 1e3);
            line!([(l0, y), (l1, y)], LINE.stroke_width(px(1.0).max(3)));
            legend.push(("reversal bands", Legend::Fill(BAND_LIGHT)));
            legend.push(("line to erase", Legend::Line(LINE, 3)));
            legend.push(("reversal in / out of band", Legend::Cross));
        }
        Condition::Writing { letter, .. } => {
            // The outline is every point within the half-width of a template stroke: discs
            // along the strokes, opaque so overlaps do not darken.
            let radius = px(geometry::LETTER_OUTLINE_HALF_WIDTH_M * 1e3);
            let strokes = geometry::letter_strokes(letter);
            for s in &strokes {
                for w in s.windows(2) {
                    let n = ((w[1] - w[0]).norm() / 0.0005).ceil().max(1.0) as usize;
                    let discs = (0..=n)
                        .map(|k| w[0] + (w[1] - w[0]) * (k as f64 / n as f64))
                        .map(|p| mm((p.x, p.y)))
                        .filter(|&p| clip::inside(p, view))
                        .map(|p| Circle::new(p, radius, OUTLINE.filled()));
                    chart.draw_series(discs)?;
                }
            }
            // Template centre lines and numbered stroke starts (coinciding starts share a label).
            let mut starts: Vec<((f64, f64), String)> = Vec::new();
            for (i, s) in strokes.iter().enumerate() {
                let pts: Vec<(f64, f64)> = s.iter().map(|p| mm((p.x, p.y))).collect();
                dashed!(pts, GOOD.stroke_width(1));
                match starts
                    .iter_mut()
                    .find(|(p, _)| (p.0 - pts[0].0).hypot(p.1 - pts[0].1) < 1.0)
                {
                    Some((_, label)) => label.push_str(&format!(",{}", i + 1)),
                    None => starts.push((pts[0], format!("{}", i + 1))),
                }
            }
            for (p, label) in starts {
                chart.draw_series(std::iter::once(Circle::new(p, 6, GOOD.filled())))?;
                let style = font(20.0).color(&GOOD);
                chart.draw_series(std::iter::once(Text::new(
                    label,
                    (p.0 - 4.0, p.1 + 3.5),
                    style,
                )))?;
            }
            legend.push((
                "letter outline, numbered stroke starts",
                Legend::Fill(OUTLINE),
            ));
        }
    }

    // A person held the master: where it went, against where the slave went (the master is
    // restrained by nothing but the hand and the bilateral coupling).
    if summary.demonstration.is_some() {
        let master: Vec<(f64, f64)> = samples
            .iter()
            .filter(|r| r.tip_m_x.is_finite() && r.tip_m_y.is_finite())
            .map(|r| mm((r.tip_m_x, r.tip_m_y)))
            .collect();
        line!(master, super::MASTER.stroke_width(1));
        legend.push(("master tip path", Legend::Line(super::MASTER, 1)));
    }
    line!(path, PATH.stroke_width(1));
    legend.push(("slave tip path", Legend::Line(PATH, 1)));
    // Pen ink is a bold line; eraser contact is the patch it swept (opaque, drawn every
    // 0.5 mm of travel, under the line it should have erased).
    let erasing = matches!(condition, Condition::Erasing { .. });
    if erasing {
        let (hx, hy) = (ERASER_HALF_X_M * 1e3, ERASER_HALF_Y_M * 1e3);
        let mut last = (f64::NAN, f64::NAN);
        let mut patches = Vec::new();
        for p in marks.iter().map(|m| mm((m.x_m, m.y_m))) {
            // NaN (the first mark) also starts a new patch.
            if (p.0 - last.0).hypot(p.1 - last.1) >= 0.5 || last.0.is_nan() {
                last = p;
                let rect = [
                    (p.0 - hx, p.1 - hy),
                    (p.0 + hx, p.1 - hy),
                    (p.0 + hx, p.1 + hy),
                    (p.0 - hx, p.1 + hy),
                ];
                let r = clip::polygon(&rect, view);
                if r.len() >= 3 {
                    patches.push(Polygon::new(r, ERASER_FILL.filled()));
                }
            }
        }
        chart.draw_series(patches)?;
    } else {
        for stroke in marks.chunk_by(|a, b| b.cycle == a.cycle + 1) {
            let pts: Vec<(f64, f64)> = stroke.iter().map(|m| mm((m.x_m, m.y_m))).collect();
            if pts.len() == 1 && clip::inside(pts[0], view) {
                chart.draw_series(std::iter::once(Circle::new(pts[0], 2, INK.filled())))?;
            }
            line!(pts, INK.stroke_width(3));
        }
    }
    if erasing {
        legend.push(("eraser contact", Legend::Fill(ERASER_FILL)));
        let y = geometry::ERASING_LINE_Y_M * 1e3;
        let [l0, l1] = geometry::ERASING_LINE_X_M.map(|v| v * 1e3);
        line!([(l0, y), (l1, y)], LINE.stroke_width(2));
    } else {
        legend.push(("ink", Legend::Line(INK, 3)));
    }
    if let TaskMeasure::Erasing { reversal_x_m, .. } = &summary.measure {
        let y = geometry::ERASING_LINE_Y_M * 1e3;
        let [b0, b1] = geometry::ERASING_REVERSAL_BAND_M;
        for (k, &x) in reversal_x_m.iter().enumerate() {
            let colour = if (b0..=b1).contains(&x.abs()) {
                GOOD
            } else {
                BAD
            };
            // Stagger successive reversals so they do not hide each other.
            let dy = 4.0 + 1.2 * (k / 2 % 8) as f64;
            let p = (x * 1e3, if x > 0.0 { y + dy } else { y - dy });
            if clip::inside(p, view) {
                chart.draw_series(std::iter::once(Cross::new(p, 6, colour.stroke_width(2))))?;
            }
        }
    }
    for (label, kind) in legend {
        let series = chart.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?;
        series.label(label);
        match kind {
            Legend::Line(c, w) => series
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], c.stroke_width(w))),
            Legend::Fill(c) => series
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], c.filled())),
            Legend::Cross => series.legend(|(x, y)| {
                EmptyElement::at((x, y))
                    + Cross::new((6, 0), 5, GOOD.stroke_width(2))
                    + Cross::new((18, 0), 5, BAD.stroke_width(2))
            }),
        };
    }
    chart
        .configure_series_labels()
        .label_font(font(15.0))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(180, 180, 180))
        .position(SeriesLabelPosition::LowerRight)
        .draw()?;
    Ok(())
}

/// Erasing: slave (solid) and master (dashed) tip x against time over the reversal bands,
/// with the detected reversals.
pub(super) fn draw_sweep(
    area: &Area,
    samples: &[SampleRecord],
    summary: &TrialSummary,
) -> DrawResult {
    let kin = TouchKinematics::TOUCH;
    let t0 = samples[0].time_s;
    let xs: Vec<(f64, f64)> = samples
        .iter()
        .map(|r| (r.time_s - t0, slave_xy(r).0 * 1e3))
        .collect();
    let xm: Vec<(f64, f64)> = samples
        .iter()
        .map(|r| {
            let x = if r.tip_m_x.is_finite() {
                r.tip_m_x
            } else {
                kin.forward(&r.theta_m()).x
            };
            (r.time_s - t0, x * 1e3)
        })
        .collect();
    let t_end = xs.last().map_or(1.0, |p| p.0).max(1e-3);
    let b = geometry::ERASING_REVERSAL_BAND_M.map(|v| v * 1e3);
    let (y0, y1) = padded_range(
        xs.iter()
            .chain(&xm)
            .map(|p| p.1)
            .chain([-b[1] - 5.0, b[1] + 5.0]),
        10.0,
    );
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN_PX)
        .caption("tip x over time", font(20.0))
        .x_label_area_size(X_LABEL_PX)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(0.0..t_end, y0..y1)?;
    chart
        .configure_mesh()
        .label_style(font(14.0))
        .axis_desc_style(font(15.0))
        .x_desc("time [s]")
        .y_desc("x [mm]")
        .y_label_formatter(&|v| format!("{v:.0}"))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    for (lo, hi) in [(b[0], b[1]), (-b[1], -b[0])] {
        chart.draw_series(std::iter::once(Rectangle::new(
            [(0.0, lo), (t_end, hi)],
            BAND.mix(0.3).filled(),
        )))?;
    }
    chart.draw_series(LineSeries::new(xs, super::SLAVE.stroke_width(2)))?;
    chart.draw_series(DashedLineSeries::new(
        xm,
        7,
        5,
        super::MASTER.stroke_width(2),
    ))?;
    if let TaskMeasure::Erasing {
        reversal_x_m,
        reversal_time_s,
        ..
    } = &summary.measure
    {
        let [b0, b1] = geometry::ERASING_REVERSAL_BAND_M;
        for (&x, &t) in reversal_x_m.iter().zip(reversal_time_s) {
            let colour = if (b0..=b1).contains(&x.abs()) {
                GOOD
            } else {
                BAD
            };
            chart.draw_series(std::iter::once(Cross::new(
                (t, x * 1e3),
                6,
                colour.stroke_width(2),
            )))?;
        }
    }
    Ok(())
}
