//! Automatic success judges of the three tasks (PAPER-NOTES "success" row), measured on the
//! marks the tool left on the paper ([`TraceRecord`]s) and, for erasing, on the slave tip path.
//!
//! Every threshold is a named constant with the reason for its value, so a result can be
//! traced back to a number a person can argue with. Marks are compared in the paper plane
//! (x, y); their z only says the tool touched.

use dataset::TraceRecord;
use nalgebra::Vector2;
use shared::task::geometry::{self, Ruler};

/// Length of one control cycle, s (the judges count cycles).
pub const CYCLE_S: f64 = 0.001;

fn xy(m: &TraceRecord) -> Vector2<f64> {
    Vector2::new(m.x_m, m.y_m)
}

/// Path length of marks, summing only segments between consecutive cycles: a pen lift is not
/// ink, m.
fn ink_length_m(marks: &[TraceRecord]) -> f64 {
    marks
        .windows(2)
        .filter(|w| w[1].cycle == w[0].cycle + 1)
        .map(|w| (xy(&w[1]) - xy(&w[0])).norm())
        .sum()
}

// ------------------------------------------------------------------------------------------
// Drawing

/// How far on the open side of the edge a mark may lie and still be "along the edge", m.
/// The pencil tip (radius 0.5 mm) pressed against the edge leaves ink at −0.5 mm; 3 mm keeps
/// a line that is drawn against the edge with some wobble and rejects a free-hand line
/// drawn beside it.
pub const RULER_BAND_M: f64 = 0.003;
/// How far into the ruler's body a mark may seem to lie, m: the tip radius (0.5 mm), to
/// absorb the contact model's penetration. Ink cannot really be under the ruler.
pub const RULER_BODY_TOLERANCE_M: f64 = 0.0005;
/// Where the ruler begins, measured back from the pivot along the edge (marks beyond either
/// end of the ruler are not along its edge).
pub use geometry::RULER_BEFORE_PIVOT_M;
/// Resolution at which ink along the edge is binned, m.
pub const DRAWING_BIN_M: f64 = 0.001;
/// Longest hole in a line that still counts as one line, m: a light moment of the pencil
/// leaves a faint gap a reader still sees as one line; more than 2 mm is two lines.
pub const DRAWING_MAX_GAP_M: f64 = 0.002;

/// Result of [`judge_drawing`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawingVerdict {
    /// Longest line along the edge (holes ≤ [`DRAWING_MAX_GAP_M`] bridged), m.
    pub line_along_edge_m: f64,
    /// Total length of ink anywhere, m.
    pub ink_length_m: f64,
    /// `line_along_edge_m ≥ DRAWING_SUCCESS_LENGTH_M`.
    pub success: bool,
}

/// Drawing succeeds when a line of at least [`geometry::DRAWING_SUCCESS_LENGTH_M`] runs along
/// the ruler edge: marks with `−RULER_BAND_M ≤ into_body ≤ RULER_BODY_TOLERANCE_M` and within
/// the ruler's length are projected onto the edge, binned at [`DRAWING_BIN_M`], and the
/// longest run of covered bins with holes ≤ [`DRAWING_MAX_GAP_M`] is the line length
/// (first to last covered bin, both included).
pub fn judge_drawing(marks: &[TraceRecord], ruler: &Ruler) -> DrawingVerdict {
    let along_max = geometry::RULER_LENGTH_M - RULER_BEFORE_PIVOT_M;
    let mut bins: Vec<i64> = marks
        .iter()
        .map(xy)
        .filter(|&p| {
            let d = ruler.into_body(p);
            let a = ruler.along(p);
            (-RULER_BAND_M..=RULER_BODY_TOLERANCE_M).contains(&d)
                && (-RULER_BEFORE_PIVOT_M..=along_max).contains(&a)
        })
        .map(|p| (ruler.along(p) / DRAWING_BIN_M).floor() as i64)
        .collect();
    bins.sort_unstable();
    bins.dedup();
    let max_step = (DRAWING_MAX_GAP_M / DRAWING_BIN_M).round() as i64 + 1;
    let mut best = 0i64;
    let mut start = 0usize;
    for i in 0..bins.len() {
        if i > 0 && bins[i] - bins[i - 1] > max_step {
            start = i;
        }
        best = best.max(bins[i] - bins[start] + 1);
    }
    let line = best as f64 * DRAWING_BIN_M;
    DrawingVerdict {
        line_along_edge_m: line,
        ink_length_m: ink_length_m(marks),
        success: line >= geometry::DRAWING_SUCCESS_LENGTH_M - 1e-9,
    }
}

// ------------------------------------------------------------------------------------------
// Erasing

/// Hysteresis of reversal detection, m: an extremum of x is a reversal once the tip has moved
/// this far back from it (and had moved at least this far towards it). The demonstrations
/// sweep ±35 mm; 5 mm ignores tremor, force ripple and the slave's small recoil.
pub const REVERSAL_HYSTERESIS_M: f64 = 0.005;
/// Longest time without a reversal before the robot counts as stopped, s. The demonstrations
/// reverse about every 0.6 s; 2 s is three missed reversals.
pub const STOP_TIMEOUT_S: f64 = 2.0;
/// Time allowed at the start to reach the paper before the stop timeout applies, s: the
/// first reversal must come within `STARTUP_S + STOP_TIMEOUT_S`.
pub const STARTUP_S: f64 = 1.0;
/// At least one reversal per this much run after [`STARTUP_S`], s: a slow sweep that never
/// stops is still too slow to erase (the demonstrations need 0.6 s).
pub const REVERSAL_PERIOD_ALLOWANCE_S: f64 = 1.5;
/// Fewest reversals in any trial: one at each end.
pub const MIN_REVERSALS: usize = 2;
/// Half-size of the eraser's contact patch along x, m (what one mark erases).
pub const ERASER_HALF_X_M: f64 = 0.005;
/// Half-size of the eraser's contact patch along y, m.
pub const ERASER_HALF_Y_M: f64 = 0.004;
/// Cell size of the line when measuring how much was erased, m.
pub const ERASING_CELL_M: f64 = 0.001;

/// Reversals a trial of `duration_s` needs: `⌊(duration − STARTUP_S) / 1.5 s⌋`, at least
/// [`MIN_REVERSALS`] (8 s validation run: 4; 10 s demonstration: 6).
pub fn min_reversals(duration_s: f64) -> usize {
    let n = ((duration_s - STARTUP_S) / REVERSAL_PERIOD_ALLOWANCE_S).floor();
    (n.max(0.0) as usize).max(MIN_REVERSALS)
}

/// One turning point of the reciprocating motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reversal {
    /// Cycle of the extremum.
    pub cycle: u64,
    /// Tip x there, m.
    pub x_m: f64,
    /// `true` for a maximum of x (right end), `false` for a minimum (left end).
    pub right: bool,
}

impl Reversal {
    /// Whether it lies in the success band of its own side: a right reversal at
    /// `+ERASING_REVERSAL_BAND_M`, a left one at `−ERASING_REVERSAL_BAND_M`.
    pub fn in_band(&self) -> bool {
        let [lo, hi] = geometry::ERASING_REVERSAL_BAND_M;
        let x = if self.right { self.x_m } else { -self.x_m };
        (lo..=hi).contains(&x)
    }
}

/// Result of [`judge_erasing`].
#[derive(Debug, Clone, PartialEq)]
pub struct ErasingVerdict {
    /// Every reversal, in time order (maxima and minima alternate by construction).
    pub reversals: Vec<Reversal>,
    /// Reversals inside the band of their side.
    pub reversals_in_band: usize,
    /// Reversals the trial's length requires ([`min_reversals`]).
    pub reversals_required: usize,
    /// No stop: first reversal by `STARTUP_S + STOP_TIMEOUT_S`, then no gap (the tail to the
    /// end of the trial included) longer than [`STOP_TIMEOUT_S`].
    pub kept_running: bool,
    /// Fraction of the line's 1 mm cells an eraser mark covered (0..1).
    pub erased_fraction: f64,
    /// Enough reversals, all in band on alternating sides, and kept running.
    pub success: bool,
}

/// Reversals of `x_m` (one sample per cycle, the first at `first_cycle`), with hysteresis
/// [`REVERSAL_HYSTERESIS_M`]. Non-finite samples are skipped. The starting point is never a
/// reversal: the motion had not come from anywhere.
pub fn reversals(x_m: &[f64], first_cycle: u64) -> Vec<Reversal> {
    let h = REVERSAL_HYSTERESIS_M;
    let mut out = Vec::new();
    // Highest and lowest point since the last reversal (cycle, x), and the current direction.
    let mut hi: Option<(u64, f64)> = None;
    let mut lo: Option<(u64, f64)> = None;
    let mut up: Option<bool> = None;
    for (i, &x) in x_m.iter().enumerate() {
        if !x.is_finite() {
            continue;
        }
        let c = first_cycle + i as u64;
        let (h0, l0) = (*hi.get_or_insert((c, x)), *lo.get_or_insert((c, x)));
        if x > h0.1 {
            hi = Some((c, x));
        }
        if x < l0.1 {
            lo = Some((c, x));
        }
        match up {
            None => {
                if x - l0.1 >= h {
                    up = Some(true);
                } else if h0.1 - x >= h {
                    up = Some(false);
                }
            }
            Some(true) if h0.1 - x >= h => {
                out.push(Reversal {
                    cycle: h0.0,
                    x_m: h0.1,
                    right: true,
                });
                (up, hi, lo) = (Some(false), Some((c, x)), Some((c, x)));
            }
            Some(false) if x - l0.1 >= h => {
                out.push(Reversal {
                    cycle: l0.0,
                    x_m: l0.1,
                    right: false,
                });
                (up, hi, lo) = (Some(true), Some((c, x)), Some((c, x)));
            }
            Some(_) => {}
        }
    }
    out
}

/// Erasing succeeds when the eraser kept reciprocating (PAPER-NOTES: "stopping = failure")
/// and every reversal fell in the success band on alternating sides; see [`ErasingVerdict`].
/// `tip_x_m` is the slave tip x of every cycle of the run (1 ms apart, from the joint angles
/// by forward kinematics), starting at `first_cycle`; `marks` are the eraser's contacts.
pub fn judge_erasing(tip_x_m: &[f64], first_cycle: u64, marks: &[TraceRecord]) -> ErasingVerdict {
    let revs = reversals(tip_x_m, first_cycle);
    let duration_s = tip_x_m.len() as f64 * CYCLE_S;
    let required = min_reversals(duration_s);
    let in_band = revs.iter().filter(|r| r.in_band()).count();
    let end_cycle = first_cycle + tip_x_m.len() as u64;
    let max_gap = (STOP_TIMEOUT_S / CYCLE_S).round() as u64;
    let kept_running = match (revs.first(), revs.last()) {
        (Some(first), Some(last)) => {
            first.cycle - first_cycle <= ((STARTUP_S + STOP_TIMEOUT_S) / CYCLE_S).round() as u64
                && revs.windows(2).all(|w| w[1].cycle - w[0].cycle <= max_gap)
                && end_cycle.saturating_sub(last.cycle) <= max_gap
        }
        _ => false,
    };
    let alternating = revs.windows(2).all(|w| w[0].right != w[1].right);
    ErasingVerdict {
        success: kept_running && alternating && revs.len() >= required && in_band == revs.len(),
        reversals: revs,
        reversals_in_band: in_band,
        reversals_required: required,
        kept_running,
        erased_fraction: erased_fraction(marks),
    }
}

/// Fraction of the 1 mm cells of the line (x in `ERASING_LINE_X_M` at `ERASING_LINE_Y_M`)
/// whose centre lay under the eraser patch (±[`ERASER_HALF_X_M`], ±[`ERASER_HALF_Y_M`]) of at
/// least one mark.
pub fn erased_fraction(marks: &[TraceRecord]) -> f64 {
    let [x0, x1] = geometry::ERASING_LINE_X_M;
    let n = ((x1 - x0) / ERASING_CELL_M).round() as usize;
    let mut hit = vec![false; n];
    for m in marks {
        if (m.y_m - geometry::ERASING_LINE_Y_M).abs() > ERASER_HALF_Y_M || !m.x_m.is_finite() {
            continue;
        }
        // Cells k with |x0 + (k + ½)·cell − x| ≤ half_x.
        let lo = ((m.x_m - ERASER_HALF_X_M - x0) / ERASING_CELL_M - 0.5)
            .ceil()
            .max(0.0);
        let hi = ((m.x_m + ERASER_HALF_X_M - x0) / ERASING_CELL_M - 0.5).floor();
        if hi < 0.0 {
            continue;
        }
        for cell in hit.iter_mut().take(hi as usize + 1).skip(lo as usize) {
            *cell = true;
        }
    }
    hit.iter().filter(|&&h| h).count() as f64 / n as f64
}

pub mod writing;
pub use writing::{
    judge_writing, strokes, WritingVerdict, DEMONSTRATION_LETTERS, MIN_STROKE_M,
    MIN_TEMPLATE_COVERAGE, STROKE_END_TOLERANCE_M, VALIDATION_LETTERS, WRITING_BIN_M,
};

#[cfg(test)]
mod tests;
