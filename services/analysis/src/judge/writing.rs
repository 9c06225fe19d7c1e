//! The writing judge: letters written inside their outline, in the right stroke order, the
//! required number of times in a row.

use super::{ink_length_m, xy};
use dataset::TraceRecord;
use nalgebra::Vector2;
use shared::task::geometry::{self, Stroke, LETTER_OUTLINE_HALF_WIDTH_M};
use shared::task::Letter;

pub use shared::task::{DEMONSTRATION_LETTERS, VALIDATION_LETTERS};
/// Strokes with less ink than this are dropped, m: the dot a pen leaves when it touches down
/// or lifts off is not a stroke of the letter.
pub const MIN_STROKE_M: f64 = 0.002;
/// How far a stroke may start (end) from its template's start (end), m: about a quarter of the
/// letter width, so a stroke begun at the wrong corner or drawn backwards fails.
pub const STROKE_END_TOLERANCE_M: f64 = 0.006;
/// Fraction of a template stroke's length the ink must cover: a stroke that stops half way is
/// not the stroke, while 20 % allows rounded corners and a late touch-down.
pub const MIN_TEMPLATE_COVERAGE: f64 = 0.8;
/// Resolution of the coverage measurement along the template, m.
pub const WRITING_BIN_M: f64 = 0.001;

/// Result of [`judge_writing`].
#[derive(Debug, Clone, PartialEq)]
pub struct WritingVerdict {
    /// Letter instances found (the last one may be incomplete).
    pub letters_attempted: usize,
    /// Longest run of consecutive correct instances.
    pub longest_correct_run: usize,
    /// The first reason an instance was not correct (which instance, which stroke, what), or
    /// why there were too few letters; `None` when every instance was correct and enough.
    pub first_failure: Option<String>,
    /// `longest_correct_run ≥ required`.
    pub success: bool,
    /// Correct letter instances wherever they begin: the strokes are scanned in order, and a
    /// run of the template's stroke count that passes every stroke check counts as one letter
    /// and is consumed whole; otherwise the scan moves on by one stroke. Not part of the
    /// verdict, which does not re-synchronise. It says how many letters a failed trial wrote
    /// correctly even when one extra or missing stroke put every later one out of order.
    pub letters_correct_anywhere: usize,
    /// Consecutive pairs of strokes in the template's order: each stroke is read as the
    /// template stroke whose shape it follows best ([`nearest_template_stroke`]), and a
    /// pair counts when the second is the one that follows the first in the template
    /// (cyclically: B's stem after its bowls). Not part of the verdict; it says whether a
    /// failed trial kept the stroke order, whatever the strokes' precision.
    pub strokes_in_order: usize,
    /// Consecutive pairs of strokes (strokes − 1, or 0).
    pub stroke_pairs: usize,
}

/// The strokes of `marks`: split wherever the cycle numbers jump by more than one (the pen
/// lifted), dropping strokes with less than [`MIN_STROKE_M`] of ink.
pub fn strokes(marks: &[TraceRecord]) -> Vec<&[TraceRecord]> {
    marks
        .chunk_by(|a, b| b.cycle == a.cycle + 1)
        .filter(|s| ink_length_m(s) >= MIN_STROKE_M)
        .collect()
}

/// Writing succeeds when `required` consecutive letter instances are correct. Strokes (see
/// [`strokes`]) are consumed in order, as many per instance as the template of `letter` has
/// (A: 3, B: 2). An instance is correct iff each stroke matches the template stroke of the
/// same index: it starts and ends within [`STROKE_END_TOLERANCE_M`] of the template's start
/// and end, all its ink lies within [`LETTER_OUTLINE_HALF_WIDTH_M`] of the template polyline,
/// and its ink, projected on the template, covers ≥ [`MIN_TEMPLATE_COVERAGE`] of it in
/// [`WRITING_BIN_M`] bins. Strokes are not re-synchronised after a failure: an extra or a
/// missing stroke puts every later stroke in the wrong place, as a wrong stroke order should.
pub fn judge_writing(marks: &[TraceRecord], letter: Letter, required: usize) -> WritingVerdict {
    let template = geometry::letter_strokes(letter);
    let all = strokes(marks);
    let mut first_failure = None;
    let (mut run, mut best, mut attempted) = (0usize, 0usize, 0usize);
    for (k, instance) in all.chunks(template.len()).enumerate() {
        attempted += 1;
        let result = if instance.len() < template.len() {
            Err(format!(
                "letter {}: only {} of {} strokes before the trial ended",
                k + 1,
                instance.len(),
                template.len()
            ))
        } else {
            instance
                .iter()
                .zip(&template)
                .enumerate()
                .try_for_each(|(j, (ink, tpl))| {
                    check_stroke(ink, tpl).map_err(|why| {
                        format!(
                            "letter {}, stroke {} of {}: {why}",
                            k + 1,
                            j + 1,
                            template.len()
                        )
                    })
                })
        };
        match result {
            Ok(()) => {
                run += 1;
                best = best.max(run);
            }
            Err(why) => {
                run = 0;
                first_failure.get_or_insert(why);
            }
        }
    }
    if first_failure.is_none() && best < required {
        first_failure = Some(format!(
            "only {attempted} letter(s) written, {required} needed in a row"
        ));
    }
    let (strokes_in_order, stroke_pairs) = stroke_order(&all, &template);
    WritingVerdict {
        strokes_in_order,
        stroke_pairs,
        letters_attempted: attempted,
        longest_correct_run: best,
        first_failure,
        success: best >= required,
        letters_correct_anywhere: letters_correct_anywhere(&all, &template),
    }
}

/// (pairs in the template's order, pairs) over consecutive strokes; see
/// [`WritingVerdict::strokes_in_order`].
fn stroke_order(all: &[&[TraceRecord]], template: &[Stroke]) -> (usize, usize) {
    let read: Vec<usize> = all
        .iter()
        .map(|ink| nearest_template_stroke(ink, template))
        .collect();
    let kept = read
        .windows(2)
        .filter(|w| w[1] == (w[0] + 1) % template.len())
        .count();
    (kept, read.len().saturating_sub(1))
}

/// The index of the template stroke whose shape `ink` follows best: the mean distance of its
/// marks to each template polyline, the ink moved so that it starts where that stroke starts
/// (a letter written a few mm aside is still read stroke by stroke).
pub fn nearest_template_stroke(ink: &[TraceRecord], template: &[Stroke]) -> usize {
    let mean_distance = |tpl: &Stroke| {
        let (Some(first), Some(start)) = (ink.first(), tpl.first()) else {
            return f64::INFINITY;
        };
        let shift = start - xy(first);
        ink.iter()
            .map(|m| nearest_on_polyline(tpl, xy(m) + shift).0)
            .sum::<f64>()
            / ink.len() as f64
    };
    template
        .iter()
        .map(mean_distance)
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0, |(i, _)| i)
}

fn letters_correct_anywhere(all: &[&[TraceRecord]], template: &[Stroke]) -> usize {
    let (mut i, mut correct) = (0, 0);
    while i + template.len() <= all.len() {
        let letter = &all[i..i + template.len()];
        if letter
            .iter()
            .zip(template)
            .all(|(ink, tpl)| check_stroke(ink, tpl).is_ok())
        {
            correct += 1;
            i += template.len();
        } else {
            i += 1;
        }
    }
    correct
}

fn mm(m: f64) -> String {
    format!("{:.1} mm", m * 1000.0)
}

/// Why `ink` is not the template stroke `tpl`, if it is not.
fn check_stroke(ink: &[TraceRecord], tpl: &Stroke) -> Result<(), String> {
    let (Some(first), Some(last)) = (ink.first(), ink.last()) else {
        return Err("no ink".into());
    };
    let (Some(t0), Some(t1)) = (tpl.first(), tpl.last()) else {
        return Err("empty template".into());
    };
    let d0 = (xy(first) - t0).norm();
    if d0 > STROKE_END_TOLERANCE_M {
        return Err(format!(
            "starts {} from the template start (limit {})",
            mm(d0),
            mm(STROKE_END_TOLERANCE_M)
        ));
    }
    let d1 = (xy(last) - t1).norm();
    if d1 > STROKE_END_TOLERANCE_M {
        return Err(format!(
            "ends {} from the template end (limit {})",
            mm(d1),
            mm(STROKE_END_TOLERANCE_M)
        ));
    }
    let length = polyline_length_m(tpl);
    let bins = ((length / WRITING_BIN_M).ceil() as usize).max(1);
    let mut hit = vec![false; bins];
    for m in ink {
        let (dist, s) = nearest_on_polyline(tpl, xy(m));
        if dist > LETTER_OUTLINE_HALF_WIDTH_M {
            return Err(format!(
                "ink at ({:.1}, {:.1}) mm is {} from the template, outside the outline (half-width {})",
                m.x_m * 1000.0,
                m.y_m * 1000.0,
                mm(dist),
                mm(LETTER_OUTLINE_HALF_WIDTH_M)
            ));
        }
        hit[((s / WRITING_BIN_M) as usize).min(bins - 1)] = true;
    }
    let coverage = hit.iter().filter(|&&h| h).count() as f64 / bins as f64;
    if coverage < MIN_TEMPLATE_COVERAGE {
        return Err(format!(
            "covers {:.0} % of the template stroke (needs {:.0} %)",
            coverage * 100.0,
            MIN_TEMPLATE_COVERAGE * 100.0
        ));
    }
    Ok(())
}

/// Fraction of the ink (every mark) within [`LETTER_OUTLINE_HALF_WIDTH_M`] of some stroke of
/// `letter`'s template, whatever the stroke order: how much of what was written lies inside
/// the outline. Not part of the verdict; it says how near a failed letter came. 0 without ink.
pub fn ink_inside_outline(marks: &[TraceRecord], letter: Letter) -> f64 {
    if marks.is_empty() {
        return 0.0;
    }
    let template = geometry::letter_strokes(letter);
    let inside = marks
        .iter()
        .filter(|m| {
            template
                .iter()
                .any(|s| nearest_on_polyline(s, xy(m)).0 <= LETTER_OUTLINE_HALF_WIDTH_M)
        })
        .count();
    inside as f64 / marks.len() as f64
}

fn polyline_length_m(line: &[Vector2<f64>]) -> f64 {
    line.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Distance from `p` to the polyline and the arc length of the nearest point, m.
fn nearest_on_polyline(line: &[Vector2<f64>], p: Vector2<f64>) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    let mut arc = 0.0;
    if let [only] = line {
        return ((p - only).norm(), 0.0);
    }
    for w in line.windows(2) {
        let (a, b) = (w[0], w[1]);
        let ab = b - a;
        let len2 = ab.norm_squared();
        let t = if len2 > 0.0 {
            ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (a + ab * t - p).norm();
        if d < best.0 {
            best = (d, arc + t * len2.sqrt());
        }
        arc += len2.sqrt();
    }
    best
}
