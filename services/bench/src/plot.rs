//! One PNG per section: per row, our figure beside its baseline (the compared metric, log
//! scale), the rows named underneath. The font is the vendored DejaVu Sans of `bilateral`'s
//! plots, registered with plotters so no system font library is needed.

use crate::report::{Metric, Row};
use anyhow::anyhow;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::OnceLock;

const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../../analysis/assets/DejaVuSans.ttf");
const OURS: RGBColor = RGBColor(31, 90, 180);
const BASE: RGBColor = RGBColor(150, 150, 150);

fn register_font() -> anyhow::Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    ok.then_some(())
        .ok_or_else(|| anyhow!("the vendored font could not be loaded"))
}

fn figure(r: &Row, ours: bool) -> f64 {
    let e = if ours { &r.ours } else { &r.baseline };
    match (r.metric, e.pct, e.value) {
        (Metric::P50, Some(p), _) => p.p50,
        (Metric::P99, Some(p), _) => p.p99,
        (_, _, Some(v)) => v,
        _ => f64::NAN,
    }
}

/// Draws `rows` (one section) into `path`.
pub fn section(path: &Path, title: &str, rows: &[&Row]) -> anyhow::Result<()> {
    if rows.is_empty() {
        return Ok(());
    }
    register_font()?;
    let e = |x: &dyn std::fmt::Display| anyhow!("{}: {x}", path.display());
    let h = 520 + 22 * rows.len() as u32;
    let root = BitMapBackend::new(path, (1200, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (chart_area, names) = root.split_vertically(480);
    let vals: Vec<f64> = rows
        .iter()
        .flat_map(|r| [figure(r, true), figure(r, false)])
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    let lo = vals.iter().cloned().fold(f64::INFINITY, f64::min).max(1e-3) / 2.0;
    let hi = vals.iter().cloned().fold(0.0, f64::max).max(lo * 4.0) * 2.0;
    let unit = rows[0].unit;
    let mut chart = ChartBuilder::on(&chart_area)
        .caption(title, (FONT, 20))
        .margin(14)
        .x_label_area_size(30)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..rows.len() as f64, (lo..hi).log_scale())
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(unit)
        .label_style((FONT, 14))
        .draw()
        .map_err(|x| e(&x))?;
    for (i, r) in rows.iter().enumerate() {
        let x = i as f64;
        chart
            .draw_series([Text::new(
                format!("{}", i + 1),
                (x + 0.45, hi / 1.6),
                (FONT, 16).into_font(),
            )])
            .map_err(|x| e(&x))?;
        for (ours, x0, x1, color) in [(true, 0.1, 0.48, OURS), (false, 0.52, 0.9, BASE)] {
            let v = figure(r, ours);
            if v.is_finite() && v > 0.0 {
                chart
                    .draw_series([Rectangle::new([(x + x0, lo), (x + x1, v)], color.filled())])
                    .map_err(|x| e(&x))?;
            }
        }
    }
    chart
        .draw_series([Rectangle::new([(0.0, lo), (0.0, lo)], OURS.filled())])
        .map_err(|x| e(&x))?
        .label("ours")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], OURS.filled()));
    chart
        .draw_series([Rectangle::new([(0.0, lo), (0.0, lo)], BASE.filled())])
        .map_err(|x| e(&x))?
        .label("baseline")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], BASE.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FONT, 14))
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()
        .map_err(|x| e(&x))?;
    for (i, r) in rows.iter().enumerate() {
        let metric = match r.metric {
            Metric::P50 => "p50",
            Metric::P99 => "p99",
            _ => "value",
        };
        let p99 = r
            .ratio_p99
            .map(|x| format!(", p99 ratio {x:.2}"))
            .unwrap_or_default();
        let text = format!(
            "{}: {} vs {} ({metric} ratio {:.2}{p99})",
            i + 1,
            r.ours.name,
            r.baseline.name,
            r.ratio
        );
        names
            .draw(&Text::new(
                text,
                (20, 6 + 22 * i as i32),
                (FONT, 14).into_font(),
            ))
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
