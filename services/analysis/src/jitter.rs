//! `jitter.png`: the distribution of each periodic process's wake-up latency and compute time
//! (log–log histograms from the processes' own hdrhistogram buckets), with the period marked,
//! so the tail that decides deadline misses is visible at a glance.

use crate::plot::{register_font, PlotError, FONT};
use plotters::prelude::*;
use shared::timing::{Bucket, TimingSummary};
use std::path::Path;

/// File name of the histogram in a run folder.
pub const JITTER_PNG: &str = "jitter.png";

const BAR: RGBColor = RGBColor(31, 90, 180);
const DEADLINE: RGBColor = RGBColor(190, 30, 30);

fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

fn panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    path: &Path,
    title: &str,
    buckets: &[Bucket],
    period_us: f64,
) -> Result<(), PlotError> {
    if buckets.is_empty() {
        area.draw(&Text::new(
            format!("{title}: not measured (lockstep steps on messages, not on a clock)"),
            (20, 40),
            (FONT, 18).into_font(),
        ))
        .map_err(|e| draw_err(path, e))?;
        return Ok(());
    }
    let x_max = buckets.iter().map(|b| b.upper_us).fold(period_us, f64::max) * 1.5;
    let y_max = buckets.iter().map(|b| b.count).max().unwrap_or(1) as f64 * 2.0;
    let total: u64 = buckets.iter().map(|b| b.count).sum();
    let beyond: u64 = buckets
        .iter()
        .filter(|b| b.upper_us > period_us)
        .map(|b| b.count)
        .sum();
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{title} ({total} cycles, {beyond} beyond the {period_us:.0} µs period)"),
            (FONT, 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((1.0f64..x_max).log_scale(), (0.5f64..y_max).log_scale())
        .map_err(|e| draw_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("µs")
        .y_desc("cycles")
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| draw_err(path, e))?;
    let mut lower: f64 = 1.0;
    chart
        .draw_series(buckets.iter().map(|b| {
            let x0 = lower.max(b.upper_us / 1.25);
            lower = b.upper_us;
            Rectangle::new([(x0, 0.5), (b.upper_us, b.count as f64)], BAR.filled())
        }))
        .map_err(|e| draw_err(path, e))?;
    chart
        .draw_series(LineSeries::new(
            [(period_us, 0.5), (period_us, y_max)],
            DEADLINE.stroke_width(2),
        ))
        .map_err(|e| draw_err(path, e))?
        .label("period (deadline)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], DEADLINE.stroke_width(2)));
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()
        .map_err(|e| draw_err(path, e))?;
    Ok(())
}

/// Draws the histograms of every `timing-*.json` in `run_dir` into `path`.
pub fn plot_jitter(path: &Path, run_dir: &Path) -> anyhow::Result<()> {
    let timings: Vec<TimingSummary> = crate::report::read_timings(run_dir)?;
    if timings.is_empty() {
        return Ok(());
    }
    register_font()?;
    let rows = timings.len() as u32;
    let root = BitMapBackend::new(path, (1400, 420 * rows)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    for (row, t) in root
        .split_evenly((timings.len(), 2))
        .chunks(2)
        .zip(&timings)
    {
        panel(
            &row[0],
            path,
            &format!("{} wake-up latency", t.process),
            &t.wake_histogram,
            t.period_us,
        )?;
        panel(
            &row[1],
            path,
            &format!("{} compute time", t.process),
            &t.compute_histogram,
            t.period_us,
        )?;
    }
    root.present().map_err(|e| draw_err(path, e))?;
    Ok(())
}
