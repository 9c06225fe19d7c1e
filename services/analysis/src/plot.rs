//! One PNG per trial that a person reads at a glance: on the left the tool path and the ink
//! over the paper with the task's geometry (`paper`), on the right the joint angles of the slave
//! and of its command and their reaction torques, with the command's τ and −τs overlaid so
//! force mirroring (or its absence) is visible. The command is the master's response in
//! teleoperation and the model's command in an autonomous run, whose 20 ms predictions are
//! marked as dots. The title says task, condition and verdict.
//!
//! Text is drawn with a vendored DejaVu Sans through plotters' `ab_glyph` backend, so no
//! system font libraries are needed on the machines that render plots.

mod clip;
mod paper;

use crate::summary::{CommandSource, TaskMeasure, TrialSummary};
use dataset::{SampleRecord, TraceRecord};
use plotters::prelude::*;
use plotters::style::FontStyle;
use shared::task::Condition;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Image size, px.
pub const SIZE_PX: (u32, u32) = (1600, 1000);
/// Font family name the font is registered under.
pub(crate) const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Slave colour (solid lines).
pub(crate) const SLAVE: RGBColor = RGBColor(31, 90, 180);
/// Master colour (dashed lines).
pub(crate) const MASTER: RGBColor = RGBColor(220, 110, 20);
/// Ink colour.
pub(crate) const INK: RGBColor = RGBColor(10, 20, 110);
/// Verdict colours.
const PASS: RGBColor = RGBColor(20, 130, 40);
const FAIL: RGBColor = RGBColor(190, 30, 30);

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The vendored font did not load (a corrupt asset).
    #[error("the vendored font could not be loaded")]
    Font,
    /// There is nothing to plot.
    #[error("the trial has no samples to plot")]
    NoSamples,
    /// Drawing or writing the PNG failed.
    #[error("cannot draw {path}: {reason}")]
    Draw {
        /// The PNG.
        path: PathBuf,
        /// What plotters reported.
        reason: String,
    },
}

pub(crate) fn register_font() -> Result<(), PlotError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    ok.then_some(()).ok_or(PlotError::Font)
}

/// Text style of `size` px in the vendored font.
pub(crate) fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font())
}

/// Draws the trial's PNG at `path` (see the module doc).
pub fn plot_trial(
    path: impl AsRef<Path>,
    samples: &[SampleRecord],
    marks: &[TraceRecord],
    condition: &Condition,
    summary: &TrialSummary,
) -> Result<(), PlotError> {
    let path = path.as_ref();
    if samples.is_empty() {
        return Err(PlotError::NoSamples);
    }
    register_font()?;
    let draw_err = |e: &dyn std::fmt::Display| PlotError::Draw {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let root = BitMapBackend::new(path, SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(&e))?;
    let (head, body) = root.split_vertically(84);
    title(&head, condition, summary).map_err(|e| draw_err(&e))?;
    let (left, right) = body.split_horizontally(640);
    if let Condition::Erasing { .. } = condition {
        // The reciprocation is the erasing task: give its x(t) the lower part of the panel.
        let (top, bottom) = left.split_vertically(500);
        paper::draw(&top, samples, marks, condition, summary).map_err(|e| draw_err(&e))?;
        paper::draw_sweep(&bottom, samples, summary).map_err(|e| draw_err(&e))?;
    } else {
        paper::draw(&left, samples, marks, condition, summary).map_err(|e| draw_err(&e))?;
    }
    let cells = right.split_evenly((3, 2));
    let source = summary.command_source;
    for j in 0..3 {
        joint_panel(&cells[2 * j], samples, j, Quantity::Angle, source)
            .map_err(|e| draw_err(&e))?;
        joint_panel(&cells[2 * j + 1], samples, j, Quantity::Torque, source)
            .map_err(|e| draw_err(&e))?;
    }
    root.present().map_err(|e| draw_err(&e))?;
    Ok(())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;
type DrawResult =
    Result<(), DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>>;

/// The headline: task, condition, verdict; then the numbers that explain it.
fn title(area: &Area, condition: &Condition, s: &TrialSummary) -> DrawResult {
    let (verdict, colour) = if s.success {
        ("SUCCESS", PASS)
    } else {
        ("FAILURE", FAIL)
    };
    let head = format!("{}  {}", s.task, condition);
    area.draw(&Text::new(head.clone(), (20, 10), font(34.0)))?;
    let w = area.estimate_text_size(&head, &font(34.0))?.0 as i32;
    area.draw(&Text::new(verdict, (w + 50, 10), font(34.0).color(&colour)))?;
    let measure = match &s.measure {
        TaskMeasure::Drawing {
            ink_length_m,
            line_along_edge_m,
            over_ruler_before_ink,
            ..
        } => format!(
            "line along edge {:.1} mm (≥ 50 needed), ink {:.1} mm{}",
            line_along_edge_m * 1e3,
            ink_length_m * 1e3,
            if *over_ruler_before_ink {
                ", over the ruler before any ink"
            } else {
                ""
            }
        ),
        TaskMeasure::Erasing {
            erased_fraction,
            reversals,
            reversals_in_band,
            reversals_required,
            kept_running,
            ..
        } => format!(
            "reversals {reversals} ({reversals_in_band} in band, ≥ {reversals_required} needed), {}, erased {:.0} %",
            if *kept_running { "kept running" } else { "STOPPED" },
            erased_fraction * 100.0
        ),
        TaskMeasure::Writing {
            letters_required,
            letters_correct_in_a_row,
            letters_attempted,
            first_failure,
            ..
        } => format!(
            "{letters_correct_in_a_row} correct in a row of {letters_attempted} ({letters_required} needed){}",
            first_failure
                .as_ref()
                .map(|f| format!("; {f}"))
                .unwrap_or_default()
        ),
    };
    let lead = s
        .command_lead_s
        .map_or("-".into(), |l| format!("{:.0} ms", l * 1e3));
    let mrad = s.sync_rms_rad.map(|v| format!("{:.1}", v * 1e3)).join("/");
    let figures = match (s.command_source, &s.model) {
        (CommandSource::Master, _) => format!("master leads {lead}, sync RMS {mrad} mrad"),
        (CommandSource::Model, model) => format!(
            "model command leads {lead}, tracked to {mrad} mrad RMS, {} predictions",
            model.as_ref().map_or(0, |m| m.predictions)
        ),
    };
    let line = format!(
        "{measure}   |   {figures}, seed {}, {} clock, {:.2} s",
        s.seed, s.clock, s.duration_s
    );
    area.draw(&Text::new(
        line,
        (20, 54),
        font(19.0).color(&RGBColor(60, 60, 60)),
    ))?;
    Ok(())
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Quantity {
    Angle,
    Torque,
}

/// Range of finite values with 5 % headroom (and a minimum span, so flat lines are centred).
pub(crate) fn padded_range(values: impl Iterator<Item = f64>, min_span: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
    if !lo.is_finite() {
        return (-min_span / 2.0, min_span / 2.0);
    }
    let mid = (lo + hi) / 2.0;
    let half = ((hi - lo) * 1.05).max(min_span) / 2.0;
    (mid - half, mid + half)
}

/// θ (rad) or τres (N·m) of joint `j` against time: slave solid, its command dashed (the
/// master's response, or the model's command with its predictions as dots); for torque −τs
/// against the command's τ, over light grey where the tool is in contact.
fn joint_panel(
    area: &Area,
    samples: &[SampleRecord],
    j: usize,
    q: Quantity,
    source: CommandSource,
) -> DrawResult {
    let (slave, master, predictions) = joint_series(samples, j, q);
    let t0 = samples[0].time_s;
    let t = |r: &SampleRecord| r.time_s - t0;
    let t_end = samples.last().map_or(1.0, t).max(1e-3);
    let y = padded_range(
        slave.iter().chain(&master).map(|p| p.1),
        if q == Quantity::Angle { 0.02 } else { 0.01 },
    );
    let (caption, unit, s_label, m_label) = match (q, source) {
        (Quantity::Angle, CommandSource::Master) => {
            (format!("θres joint {}", j + 1), "rad", "θs", "θm")
        }
        (Quantity::Torque, CommandSource::Master) => {
            (format!("τres joint {}", j + 1), "N·m", "−τs", "τm")
        }
        (Quantity::Angle, CommandSource::Model) => {
            (format!("θres joint {}", j + 1), "rad", "θs", "θcmd (model)")
        }
        (Quantity::Torque, CommandSource::Model) => (
            format!("τres joint {}", j + 1),
            "N·m",
            "−τs",
            "τcmd (model)",
        ),
    };
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .margin_right(18)
        .caption(caption, font(20.0))
        .x_label_area_size(if j == 2 { 42 } else { 24 })
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..t_end, y.0..y.1)?;
    let mut mesh = chart.configure_mesh();
    mesh.label_style(font(14.0))
        .axis_desc_style(font(15.0))
        .y_desc(unit)
        .x_labels(8)
        .y_labels(6)
        .light_line_style(RGBColor(235, 235, 235));
    if j == 2 {
        mesh.x_desc("time [s]");
    }
    mesh.draw()?;
    if q == Quantity::Torque {
        let grey = RGBColor(225, 225, 225).filled();
        for span in contact_spans(samples) {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(span.0 - t0, y.0), (span.1 - t0, y.1)],
                grey,
            )))?;
        }
    }
    chart
        .draw_series(LineSeries::new(slave, SLAVE.stroke_width(2)))?
        .label(s_label)
        .legend(|(x, y)| PathElement::new([(x, y), (x + 24, y)], SLAVE.stroke_width(2)));
    chart
        .draw_series(DashedLineSeries::new(master, 7, 5, MASTER.stroke_width(2)))?
        .label(m_label)
        .legend(|(x, y)| PathElement::new([(x, y), (x + 24, y)], MASTER.stroke_width(2)));
    if !predictions.is_empty() {
        chart
            .draw_series(
                predictions
                    .into_iter()
                    .map(|p| Circle::new(p, 2, MASTER.filled())),
            )?
            .label("20 ms prediction")
            .legend(|(x, y)| Circle::new((x + 12, y), 3, MASTER.filled()));
    }
    chart
        .configure_series_labels()
        .label_font(font(15.0))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

type Series = Vec<(f64, f64)>;

/// What a joint panel draws, against time since the start: the slave's θ (or −τs), its
/// command's θ (or τ), and each 20 ms prediction at the cycle it applied from.
fn joint_series(samples: &[SampleRecord], j: usize, q: Quantity) -> (Series, Series, Series) {
    let t0 = samples[0].time_s;
    let t = |r: &SampleRecord| r.time_s - t0;
    let (slave, command): (Series, Series) = samples
        .iter()
        .map(|r| match q {
            Quantity::Angle => ((t(r), r.theta_s()[j]), (t(r), r.theta_command()[j])),
            Quantity::Torque => ((t(r), -r.tau_s()[j]), (t(r), r.tau_command()[j])),
        })
        .unzip();
    let predictions = SampleRecord::prediction_rows(samples)
        .map(|r| {
            let v = match q {
                Quantity::Angle => r.theta_pred()[j],
                Quantity::Torque => r.tau_pred()[j],
            };
            (t(r), v)
        })
        .filter(|p| p.1.is_finite())
        .collect();
    (slave, command, predictions)
}

/// Time spans (s) where the paper force exceeds the contact threshold.
fn contact_spans(samples: &[SampleRecord]) -> Vec<(f64, f64)> {
    samples
        .chunk_by(|a, b| {
            (a.f_paper > crate::summary::CONTACT_FORCE_N)
                == (b.f_paper > crate::summary::CONTACT_FORCE_N)
        })
        .filter(|c| c[0].f_paper > crate::summary::CONTACT_FORCE_N)
        .map(|c| (c[0].time_s, c[c.len() - 1].time_s))
        .collect()
}

#[cfg(test)]
mod tests;
