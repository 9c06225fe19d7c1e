//! The operator's plan: where a person means the tool tip to be, as minimum-jerk segments
//! between waypoints (Flash & Hogan's model of a reaching hand), per task.
//!
//! Waypoints put the tip *on* a surface (the tool just touching it); the intended force is
//! added by the operator as a depth into the surface along the segment's press directions
//! (see `operator`), so the plan stays geometric and the force stays regulated.

use crate::world::Environment;
use nalgebra::{Rotation2, Vector2, Vector3};
use rand::Rng;
use shared::task::geometry::{
    self, Ruler, DRAWING_STROKE_M, ERASING_LINE_Y_M, ERASING_REVERSAL_X_M, WRITING_CENTRE_M,
};
use shared::task::DEMONSTRATION_LETTERS;
use shared::task::{Condition, Letter};

/// How a segment moves the tip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Path {
    /// Straight line, minimum-jerk in time.
    Line {
        /// Start, m.
        from: Vector3<f64>,
        /// End, m.
        to: Vector3<f64>,
    },
    /// Along `count` points of the plan's polyline store from `first`, minimum-jerk in arc
    /// length (so the pen does not stop at every vertex of a curve).
    Polyline {
        /// Index of the first point.
        first: usize,
        /// Number of points (≥ 2).
        count: usize,
    },
}

/// One piece of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// When it starts, s from the trial's start.
    pub start_s: f64,
    /// How long it lasts, s.
    pub duration_s: f64,
    /// The motion.
    pub path: Path,
    /// The operator presses the tool down onto the paper.
    pub press_paper: bool,
    /// The operator presses the tool into the ruler (drawing).
    pub press_ruler: bool,
}

/// The plan at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanSample {
    /// Planned tip centre, m.
    pub position_m: Vector3<f64>,
    /// Planned tip velocity, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Index of the current segment.
    pub segment: u32,
    /// Pressing onto the paper.
    pub press_paper: bool,
    /// Pressing into the ruler.
    pub press_ruler: bool,
}

/// Trial-to-trial differences of a person's plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanVariation {
    /// Speed factor (1 = nominal; 1.1 = 10 % faster).
    pub speed: f64,
    /// Offset of the start (drawing, erasing) or of the whole letter (writing), m.
    pub offset_m: Vector2<f64>,
    /// Direction error of straight motions, rad.
    pub direction_error_rad: f64,
}

/// A whole trial's plan (built in `new`, never reallocated).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    segments: Vec<Segment>,
    points: Vec<Vector3<f64>>,
    /// Cumulative effort at each point of `points` (restarting at each polyline): arc length
    /// divided by the local speed factor, so a curve costs more time than a straight of the
    /// same length, m.
    effort_m: Vec<f64>,
    /// Unit normal into the ruler, horizontal (drawing only).
    pub ruler_normal: Option<Vector3<f64>>,
    /// Segments per letter, when the plan repeats a letter (writing): the letters' segments
    /// line up from segment 1 on (the first letter starts without a pen-up move, which the
    /// lead-in hold stands in for).
    letter_segments: Option<usize>,
}

/// Minimum-jerk position and rate profile: s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and ds/dτ.
#[inline]
pub fn min_jerk(tau: f64) -> (f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let t2 = t * t;
    let t3 = t2 * t;
    (
        t3 * (10.0 - 15.0 * t + 6.0 * t2),
        30.0 * t2 * (1.0 - 2.0 * t + t2),
    )
}

/// Collects segments one after another in time.
struct Builder {
    plan: Plan,
    t_s: f64,
    at: Vector3<f64>,
}

impl Builder {
    fn new(start: Vector3<f64>) -> Self {
        Self {
            plan: Plan {
                segments: Vec::with_capacity(256),
                points: Vec::with_capacity(512),
                effort_m: Vec::with_capacity(512),
                ruler_normal: None,
                letter_segments: None,
            },
            t_s: 0.0,
            at: start,
        }
    }

    fn line(&mut self, to: Vector3<f64>, duration_s: f64, paper: bool, ruler: bool) {
        self.plan.segments.push(Segment {
            start_s: self.t_s,
            duration_s,
            path: Path::Line { from: self.at, to },
            press_paper: paper,
            press_ruler: ruler,
        });
        self.t_s += duration_s;
        self.at = to;
    }

    fn hold(&mut self, duration_s: f64, paper: bool, ruler: bool) {
        self.line(self.at, duration_s, paper, ruler);
    }

    /// A pen-down polyline from the current point through `pts` (the first should be here),
    /// resampled to [`RESAMPLE_M`] and timed so that the pen slows in curves (see
    /// [`curve_speed_factor`]). It lasts its effort (arc length, curves counted longer) over
    /// `speed_m_s`.
    fn polyline(&mut self, pts: &[Vector3<f64>], speed_m_s: f64) {
        self.polyline_pressing(pts, speed_m_s, false);
    }

    /// [`Builder::polyline`], pressing into the ruler too when `ruler` is set.
    fn polyline_pressing(&mut self, pts: &[Vector3<f64>], speed_m_s: f64, ruler: bool) {
        let first = self.plan.points.len();
        for w in pts.windows(2) {
            let len = (w[1] - w[0]).norm();
            if len < MIN_STEP_M {
                // A repeated point (the letter templates join a straight to an arc at the
                // same point, up to rounding) is no corner: its direction is rounding noise,
                // and counted as a turn it would slow the whole curve by a random amount.
                continue;
            }
            let n = ((len / RESAMPLE_M).ceil() as usize).max(1);
            if self.plan.points.len() == first {
                self.plan.points.push(w[0]);
            }
            for j in 1..=n {
                self.plan
                    .points
                    .push(w[0] + (w[1] - w[0]) * (j as f64 / n as f64));
            }
        }
        if self.plan.points.len() == first {
            self.plan.points.push(self.at);
            self.plan.points.push(self.at);
        }
        let count = self.plan.points.len() - first;
        // Curvature at each vertex (turning angle over the mean adjacent length), 1/m.
        let p = &self.plan.points[first..];
        let mut kappa = vec![0.0; count];
        let mut arc = vec![0.0; count];
        for k in 1..count {
            arc[k] = arc[k - 1] + xy_of(&(p[k] - p[k - 1])).norm();
        }
        for k in 1..count.saturating_sub(1) {
            let a = xy_of(&(p[k] - p[k - 1]));
            let b = xy_of(&(p[k + 1] - p[k]));
            let (la, lb) = (a.norm(), b.norm());
            if la > 0.0 && lb > 0.0 {
                let turn = (a.perp(&b)).atan2(a.dot(&b)).abs();
                kappa[k] = turn / (0.5 * (la + lb));
            }
        }
        // Smoothed along the path (a hand anticipates a curve and leaves it gradually).
        let smooth: Vec<f64> = (0..count)
            .map(|k| {
                let (mut sum, mut weight) = (0.0, 0.0);
                for j in 0..count {
                    let d = (arc[j] - arc[k]).abs();
                    if d < CURVE_SMOOTHING_M {
                        let w = 1.0 - d / CURVE_SMOOTHING_M;
                        sum += w * kappa[j];
                        weight += w;
                    }
                }
                if weight > 0.0 {
                    sum / weight
                } else {
                    0.0
                }
            })
            .collect();
        let mut effort = 0.0;
        self.plan.effort_m.push(0.0);
        for k in 1..count {
            let f = curve_speed_factor(0.5 * (smooth[k - 1] + smooth[k]));
            effort += (arc[k] - arc[k - 1]) / f;
            self.plan.effort_m.push(effort);
        }
        let duration_s = effort / speed_m_s;
        self.plan.segments.push(Segment {
            start_s: self.t_s,
            duration_s,
            path: Path::Polyline { first, count },
            press_paper: true,
            press_ruler: ruler,
        });
        self.t_s += duration_s;
        if let Some(last) = pts.last() {
            self.at = *last;
        }
    }
}

fn xy_of(v: &Vector3<f64>) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}

/// How much slower than on a straight the pen moves on a curve of curvature `kappa_per_m`
/// (1 on a straight). Writers slow down in curves (the "two-thirds power law" of handwriting:
/// speed ∝ curvature^(−1/3)); this one caps the centripetal acceleration harder, since the
/// slave swings outward on a curve by about its acceleration over the coupling stiffness.
fn curve_speed_factor(kappa_per_m: f64) -> f64 {
    (1.0 + kappa_per_m * CURVE_LENGTH_M).powf(-CURVE_EXPONENT)
}

impl Plan {
    /// The plan of `condition` against `env`, varied by `v`, with per-stroke noise from `rng`.
    /// Segments cover at least `duration_s`.
    pub fn build<R: Rng>(
        condition: &Condition,
        env: &Environment,
        v: &PlanVariation,
        duration_s: f64,
        rng: &mut R,
    ) -> Self {
        let z = env.surface_tip_height_m();
        let rot = Rotation2::new(v.direction_error_rad);
        let k = 1.0 / v.speed;
        match *condition {
            Condition::Drawing {
                inclination_deg,
                line,
            } => {
                // One continuous motion, as a person draws along a ruler: down onto the
                // paper a little behind where the line starts and on the open side of the
                // edge, sliding into the edge and meeting it tangentially, then along what the
                // person takes for the edge's direction (off by the direction error: the
                // ruler, felt through the master, holds the pencil to its true edge). Planned
                // as one polyline, minimum-jerk in arc length, so the pencil does not stop on
                // the paper before the line. Where it lands, meets the ruler and how long the
                // line is vary from trial to trial.
                let ruler = Ruler::new(inclination_deg, line);
                let s = geometry::drawing_start_m();
                let start = Vector3::new(s.x + v.offset_m.x, s.y + v.offset_m.y, s.z);
                let along = rng.gen_range(-DRAWING_TOUCH_SPREAD_M..=DRAWING_TOUCH_SPREAD_M);
                let gap = rng.gen_range(DRAWING_APPROACH_GAP_M[0]..=DRAWING_APPROACH_GAP_M[1]);
                let run_in =
                    rng.gen_range(DRAWING_APPROACH_RUN_IN_M[0]..=DRAWING_APPROACH_RUN_IN_M[1]);
                let stroke = DRAWING_STROKE_M
                    + rng.gen_range(DRAWING_STROKE_EXTRA_M[0]..=DRAWING_STROKE_EXTRA_M[1]);
                let touch = env.ruler_touch_point(&ruler, ruler.pivot_m + ruler.direction * along);
                let meant = rot * ruler.direction;
                let land = touch - ruler.normal * gap - ruler.direction * run_in;
                let merge = touch + meant * run_in;
                let end = touch + meant * stroke;
                let at = |p: Vector2<f64>| Vector3::new(p.x, p.y, z);
                let mut b = Builder::new(start);
                b.hold(0.1 * k, false, false);
                // The slide into the edge: a quadratic Bézier with its corner at the touch
                // point (a person slides onto a ruler, they do not hit it).
                let mut pts = Vec::with_capacity(DRAWING_MERGE_POINTS + 3);
                pts.push(start);
                for i in 0..=DRAWING_MERGE_POINTS {
                    let u = i as f64 / DRAWING_MERGE_POINTS as f64;
                    let q = land * ((1.0 - u) * (1.0 - u))
                        + touch * (2.0 * u * (1.0 - u))
                        + merge * (u * u);
                    pts.push(at(q));
                }
                pts.push(at(end));
                let length: f64 = pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
                b.polyline_pressing(&pts, length / (DRAWING_MOTION_S * k), true);
                b.hold((duration_s - b.t_s).max(0.0) + 1.0, true, true);
                b.plan.ruler_normal = Some(Vector3::new(ruler.normal.x, ruler.normal.y, 0.0));
                b.plan
            }
            Condition::Erasing { .. } => {
                let y = ERASING_LINE_Y_M + v.offset_m.y;
                let x0 = -ERASING_REVERSAL_X_M + v.offset_m.x;
                let mut b = Builder::new(Vector3::new(x0, y, z));
                b.hold(0.4, true, false);
                // The stroke axis, tilted by the direction error about the start.
                let axis = rot * Vector2::x();
                let bias = rng.gen_range(-0.002..=0.002);
                let mut side = 1.0;
                while b.t_s < duration_s + 1.0 {
                    let reach = ERASING_REVERSAL_X_M + bias + rng.gen_range(-0.0015..=0.0015);
                    let x = side * reach;
                    let along = x - x0;
                    let p = Vector2::new(x0, y) + axis * along;
                    let half = 0.6 * k * (1.0 + rng.gen_range(-0.05..=0.05));
                    b.line(Vector3::new(p.x, p.y, z), half, true, false);
                    side = -side;
                }
                b.plan
            }
            Condition::Writing { letter, .. } => build_writing(letter, z, v, k, duration_s, rng),
        }
    }

    /// Segment count.
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    /// Whether the plan is empty (never, once built).
    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// The segments.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Where in its letter segment `segment` is (the same index in every letter), when the
    /// plan repeats a letter.
    pub fn letter_slot(&self, segment: usize) -> Option<usize> {
        let period = self.letter_segments?;
        (segment >= 1).then(|| (segment - 1) % period)
    }

    /// Segments per letter, when the plan repeats a letter.
    pub fn letter_segments(&self) -> Option<usize> {
        self.letter_segments
    }

    /// Where the plan starts.
    pub fn start_m(&self) -> Vector3<f64> {
        self.sample(0.0, &mut 0).position_m
    }

    /// The plan at `t_s`; `hint` is the segment found last time (time only moves forward, so
    /// the search is O(1) per cycle). Past the end it holds the last point.
    pub fn sample(&self, t_s: f64, hint: &mut usize) -> PlanSample {
        let last = self.segments.len().saturating_sub(1);
        let mut i = (*hint).min(last);
        while i > 0 && t_s < self.segments[i].start_s {
            i -= 1;
        }
        while i < last && t_s >= self.segments[i].start_s + self.segments[i].duration_s {
            i += 1;
        }
        *hint = i;
        let seg = &self.segments[i];
        let tau = if seg.duration_s > 0.0 {
            (t_s - seg.start_s) / seg.duration_s
        } else {
            1.0
        };
        let (s, ds) = min_jerk(tau);
        let rate = if seg.duration_s > 0.0 && (0.0..1.0).contains(&tau) {
            ds / seg.duration_s
        } else {
            0.0
        };
        let (position_m, velocity_m_s) = match seg.path {
            Path::Line { from, to } => (from + (to - from) * s, (to - from) * rate),
            Path::Polyline { first, count } => self.along_polyline(first, count, s, rate),
        };
        PlanSample {
            position_m,
            velocity_m_s,
            segment: i as u32,
            press_paper: seg.press_paper,
            press_ruler: seg.press_ruler,
        }
    }

    fn along_polyline(
        &self,
        first: usize,
        count: usize,
        s: f64,
        rate: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let pts = &self.points[first..first + count];
        let eff = &self.effort_m[first..first + count];
        let total = eff[count - 1];
        let target = s * total;
        let mut k = 1;
        while k < count - 1 && eff[k] < target {
            k += 1;
        }
        let de = eff[k] - eff[k - 1];
        let step = pts[k] - pts[k - 1];
        let (frac, per_effort) = if de > 0.0 {
            (((target - eff[k - 1]) / de).clamp(0.0, 1.0), step / de)
        } else {
            (1.0, Vector3::zeros())
        };
        (pts[k - 1] + step * frac, per_effort * total * rate)
    }
}

/// Pen lift between strokes, m.
const LIFT_M: f64 = 0.008;
/// Height above the paper from which the pen is lowered slowly onto it, m.
const HOVER_M: f64 = 0.0015;
/// Polyline steps shorter than this are dropped (repeated points), m.
const MIN_STEP_M: f64 = 1e-6;
/// Spacing of the resampled pen-down polylines, m.
const RESAMPLE_M: f64 = 0.001;
/// Half-width of the window over which curvature is smoothed along a stroke, m.
const CURVE_SMOOTHING_M: f64 = 0.004;
/// Drawing: spread of where along the edge the pencil first meets the ruler (±), m — a
/// person aims at "the start of the ruler's line", and lands within their reaching error.
const DRAWING_TOUCH_SPREAD_M: f64 = 0.005;
/// Drawing: how long the whole motion from the start in the air to the end of the line takes
/// a person of nominal speed, s (the paper's 3 s trials; a 15 % slower person still ends
/// before the trial does).
const DRAWING_MOTION_S: f64 = 2.1;
/// Drawing: points of the curve that slides the pencil into the edge.
const DRAWING_MERGE_POINTS: usize = 12;
/// Drawing: how far on the open side of the edge the pencil lands (uniform), m.
const DRAWING_APPROACH_GAP_M: [f64; 2] = [0.002, 0.005];
/// Drawing: how far behind the touch point along the edge it lands, and how far beyond it the
/// slide meets the edge (uniform), m.
const DRAWING_APPROACH_RUN_IN_M: [f64; 2] = [0.015, 0.03];
/// Drawing: the line drawn beyond the touch point is the nominal stroke plus this (uniform),
/// m — a person draws "a line of about 7 cm", not one of a set length (65–81 mm; the judge
/// needs 50 mm along the edge).
const DRAWING_STROKE_EXTRA_M: [f64; 2] = [0.0, 0.016];
/// Curvature scale and exponent of the curve slow-down (see [`curve_speed_factor`]).
const CURVE_LENGTH_M: f64 = 0.03;
const CURVE_EXPONENT: f64 = 0.5;
/// Letters a writing trial writes (the paper: 4 in 15 s).
const LETTERS: usize = DEMONSTRATION_LETTERS;
/// One letter's nominal period, s (scaled by the person's speed, but never so long that the
/// letters do not fit the trial: the writer was told how many to write and paces them).
const LETTER_PERIOD_S: f64 = 3.5;
/// Pressing at the first stroke's start before writing, s.
const LEAD_IN_S: f64 = 0.3;
/// Kept free at the end of the trial, s.
const TAIL_S: f64 = 0.3;
/// Pen-up move between strokes: fixed part, s, and speed, m/s.
const MOVE_BASE_S: f64 = 0.08;
const MOVE_SPEED_M_S: f64 = 0.15;
/// Lowering the pen from the lift height to the hover height, s.
const DESCEND_S: f64 = 0.08;
/// Lowering it from the hover height onto the paper, slowly, s (no bounce on landing).
const APPROACH_S: f64 = 0.1;
/// Building up the pressing force before moving, s.
const PRESS_S: f64 = 0.05;
/// Holding still, pressing, at a stroke's end and at a sharp corner, so the pen arrives
/// there before the hand lifts or turns, s.
const DWELL_S: f64 = 0.05;
/// Lifting the pen at a stroke's end, s.
const LIFT_S: f64 = 0.08;
/// Writing speed along a straight stroke at unit effort, m/s (before the strokes are scaled
/// to fill the letter's period).
const WRITE_SPEED_M_S: f64 = 0.04;

fn build_writing<R: Rng>(
    letter: Letter,
    z: f64,
    v: &PlanVariation,
    k: f64,
    duration_s: f64,
    rng: &mut R,
) -> Plan {
    let centre = Vector2::new(WRITING_CENTRE_M[0], WRITING_CENTRE_M[1]);
    let rot = Rotation2::new(v.direction_error_rad);
    let strokes = geometry::letter_strokes(letter);
    let place = |p: &Vector2<f64>, jitter: Vector2<f64>| {
        let q = centre + rot * (p - centre) + v.offset_m + jitter;
        Vector3::new(q.x, q.y, z)
    };
    let up = Vector3::new(0.0, 0.0, LIFT_M);
    let hover = Vector3::new(0.0, 0.0, HOVER_M);
    let first = place(&strokes[0][0], Vector2::zeros());
    let period = (LETTER_PERIOD_S * k).min((duration_s - LEAD_IN_S - TAIL_S) / LETTERS as f64);
    let mut b = Builder::new(first);
    b.hold(LEAD_IN_S, true, false);
    let mut pts: Vec<Vector3<f64>> = Vec::with_capacity(64);
    // Where each letter's segments begin (its first pen-up transition included).
    let mut letter_segments = [0usize; LETTERS];
    for (n, letter_first) in letter_segments.iter_mut().enumerate() {
        *letter_first = b.plan.segments.len();
        let jitter = Vector2::new(
            rng.gen_range(-0.0005..=0.0005),
            rng.gen_range(-0.0005..=0.0005),
        );
        for (si, stroke) in strokes.iter().enumerate() {
            let start = place(&stroke[0], jitter);
            if n > 0 || si > 0 {
                // Move over at the lift height, lower the pen to just above the start, put it
                // down slowly (it lands without bouncing), then build up the force.
                let d = (start + up - b.at).norm();
                b.line(
                    start + up,
                    (MOVE_BASE_S + d / MOVE_SPEED_M_S) * k,
                    false,
                    false,
                );
                b.line(start + hover, DESCEND_S * k, false, false);
                b.line(start, APPROACH_S * k, false, false);
                b.hold(PRESS_S * k, true, false);
            }
            // Pen down: split the stroke at sharp corners (a hand stops there), and dwell
            // at each stop so the pen gets there before the hand turns or lifts.
            pts.clear();
            pts.push(start);
            for (i, p) in stroke.iter().enumerate().skip(1) {
                let q = place(p, jitter);
                pts.push(q);
                let sharp = stroke.get(i + 1).is_some_and(|n| {
                    let a = (p - stroke[i - 1]).normalize();
                    let c = (n - p).normalize();
                    a.dot(&c) < 0.5
                });
                if sharp || i + 1 == stroke.len() {
                    b.polyline(&pts, WRITE_SPEED_M_S);
                    b.hold(DWELL_S * k, true, false);
                    pts.clear();
                    pts.push(q);
                }
            }
            // Lift straight up, well clear: the pen leaves the paper a little after the hand
            // and sags on the fast move over, and touching there would ink a stray stroke.
            b.line(b.at + up, LIFT_S * k, false, false);
        }
    }
    // Pen-up transitions and dwells take fixed times (scaled by the person's speed); the
    // strokes share what is left of a letter's period in proportion to their effort. Letter 2
    // (the first with a full transition in front of it) sets the scale for all four.
    let (fixed, raw) = b.plan.segments[letter_segments[1]..letter_segments[2]]
        .iter()
        .fold((0.0, 0.0), |(f, r), s| match s.path {
            Path::Polyline { .. } => (f, r + s.duration_s),
            Path::Line { .. } => (f + s.duration_s, r),
        });
    let scale = ((period - fixed) / raw).max(0.1);
    let mut t = 0.0;
    for s in &mut b.plan.segments {
        s.start_s = t;
        if matches!(s.path, Path::Polyline { .. }) {
            s.duration_s *= scale;
        }
        t += s.duration_s;
    }
    b.t_s = t;
    b.hold((duration_s - b.t_s).max(0.0) + 1.0, false, false);
    b.plan.letter_segments = Some(letter_segments[2] - letter_segments[1]);
    b.plan
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use shared::task::Task;

    fn nominal() -> PlanVariation {
        PlanVariation {
            speed: 1.0,
            offset_m: Vector2::zeros(),
            direction_error_rad: 0.0,
        }
    }

    #[test]
    fn min_jerk_starts_and_ends_at_rest() {
        assert_eq!(min_jerk(0.0), (0.0, 0.0));
        let (s, ds) = min_jerk(1.0);
        assert!((s - 1.0).abs() < 1e-12 && ds.abs() < 1e-12);
        assert!((min_jerk(0.5).0 - 0.5).abs() < 1e-12);
    }

    #[test]
    fn every_plan_is_continuous_and_long_enough() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for task in [Task::Drawing, Task::Erasing, Task::Writing] {
            for c in task.demonstration_conditions() {
                let env = Environment::new(&c);
                let d = task.demonstration_duration_s();
                let plan = Plan::build(&c, &env, &nominal(), d, &mut rng);
                let end = plan.segments().last().unwrap();
                assert!(end.start_s + end.duration_s >= d, "{c}");
                let mut hint = 0;
                let mut prev = plan.sample(0.0, &mut hint).position_m;
                for k in 1..(d * 1000.0) as usize {
                    let p = plan.sample(k as f64 * 1e-3, &mut hint).position_m;
                    assert!((p - prev).norm() < 1e-3, "{c}: jump at {k} ms");
                    prev = p;
                }
            }
        }
    }

    #[test]
    fn writing_fits_four_letters_in_a_trial() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for letter in [Letter::A, Letter::B] {
            let c = Condition::Writing {
                paper_height_m: 0.055,
                letter,
            };
            let env = Environment::new(&c);
            for speed in [0.9, 1.0, 1.1] {
                let v = PlanVariation { speed, ..nominal() };
                let plan = Plan::build(&c, &env, &v, 15.0, &mut rng);
                let last_ink = plan
                    .segments()
                    .iter()
                    .filter(|s| s.press_paper)
                    .map(|s| s.start_s + s.duration_s)
                    .fold(0.0, f64::max);
                assert!(
                    last_ink < 15.0 - TAIL_S + 1e-9,
                    "{c} at {speed}: {last_ink} s"
                );
                // Pen-down pieces: A has 3 straight strokes, B a stem and two bowls.
                let pieces = plan
                    .segments()
                    .iter()
                    .filter(|s| matches!(s.path, Path::Polyline { .. }))
                    .count();
                assert_eq!(pieces, LETTERS * 3, "{c}");
            }
        }
    }

    #[test]
    fn the_pen_slows_in_curves() {
        assert!((curve_speed_factor(0.0) - 1.0).abs() < 1e-12);
        assert!(curve_speed_factor(1.0 / 0.0075) < 0.7);
    }
}
