//! Where things are on the table, in the world frame of [`kinematics`](crate::kinematics)
//! (x right, y away from the base, z up from the table; metres). The simulator builds its
//! world from these, the operator plans against them and the judges measure against them, so
//! a change here moves all three together.

use super::condition::{Condition, Letter, ReferenceLine};
use nalgebra::{Vector2, Vector3};

/// Paper height of the drawing task (the paper does not move in experiment 1), m.
pub const DRAWING_PAPER_HEIGHT_M: f64 = 0.05;
/// Pivot of the ruler on reference line B (where the pen first touches the edge), m.
pub const DRAWING_PIVOT_B_M: [f64; 2] = [-0.03, 0.17];
/// Shift of reference lines A and C from B along depth (y), m.
pub const DRAWING_LINE_SHIFT_M: f64 = 0.008;
/// Where the pencil starts: in front of the pivot (−y) and above the paper, m.
pub const DRAWING_START_OFFSET_M: [f64; 3] = [0.0, -0.03, 0.012];
/// Height of the ruler's edge above the paper, m.
pub const RULER_HEIGHT_M: f64 = 0.004;
/// Width of the ruler across its edge, m.
pub const RULER_WIDTH_M: f64 = 0.03;
/// Length of the ruler along its edge, from 3 cm before the pivot, m.
pub const RULER_LENGTH_M: f64 = 0.15;
/// How far the ruler extends before its pivot (the rest of RULER_LENGTH_M lies after it), m.
pub const RULER_BEFORE_PIVOT_M: f64 = 0.03;
/// How far along the edge the pencil is meant to draw, m (the judge needs ≥ 5 cm).
pub const DRAWING_STROKE_M: f64 = 0.065;
/// Shortest line along the edge that counts as success (PAPER-NOTES), m.
pub const DRAWING_SUCCESS_LENGTH_M: f64 = 0.05;

/// The line to erase runs along x at this depth, m.
pub const ERASING_LINE_Y_M: f64 = 0.165;
/// Ends of the line to erase (x), m.
pub const ERASING_LINE_X_M: [f64; 2] = [-0.03, 0.03];
/// Where a demonstration reverses the eraser (±x), m.
pub const ERASING_REVERSAL_X_M: f64 = 0.035;
/// Success band for the reversal points: |x| of every reversal within this range, m.
/// Centred on the demonstrations' reversals ± 12 mm: narrower strokes leave the line ends,
/// wider ones leave the sheet area the demonstrations erased.
pub const ERASING_REVERSAL_BAND_M: [f64; 2] = [0.023, 0.047];

/// Centre of the letter box of the writing task, m.
pub const WRITING_CENTRE_M: [f64; 2] = [0.0, 0.165];
/// Letter height (along y), m.
pub const LETTER_HEIGHT_M: f64 = 0.03;
/// Letter width (along x), m.
pub const LETTER_WIDTH_M: f64 = 0.022;
/// Half-width of a letter's outline around its template strokes, m: ink farther than this
/// from the template is outside the outline.
pub const LETTER_OUTLINE_HALF_WIDTH_M: f64 = 0.004;

/// Paper height of a condition, m.
pub fn paper_height_m(c: &Condition) -> f64 {
    match *c {
        Condition::Drawing { .. } => DRAWING_PAPER_HEIGHT_M,
        Condition::Erasing { paper_height_m } | Condition::Writing { paper_height_m, .. } => {
            paper_height_m
        }
    }
}

/// The ruler of a drawing condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ruler {
    /// Point of the edge where the pen first touches it, m (x, y).
    pub pivot_m: Vector2<f64>,
    /// Unit vector along the edge, the drawing direction ("to the right").
    pub direction: Vector2<f64>,
    /// Unit normal of the edge, pointing into the ruler's body.
    pub normal: Vector2<f64>,
}

impl Ruler {
    /// The ruler at `inclination_deg` on `line`.
    pub fn new(inclination_deg: f64, line: ReferenceLine) -> Self {
        let shift = match line {
            ReferenceLine::A => -DRAWING_LINE_SHIFT_M,
            ReferenceLine::B => 0.0,
            ReferenceLine::C => DRAWING_LINE_SHIFT_M,
        };
        let a = inclination_deg.to_radians();
        Self {
            pivot_m: Vector2::new(DRAWING_PIVOT_B_M[0], DRAWING_PIVOT_B_M[1] + shift),
            direction: Vector2::new(a.cos(), a.sin()),
            normal: Vector2::new(-a.sin(), a.cos()),
        }
    }

    /// Distance along the edge from the pivot, m.
    pub fn along(&self, p: Vector2<f64>) -> f64 {
        (p - self.pivot_m).dot(&self.direction)
    }

    /// Signed distance into the ruler's body (negative on the open side), m.
    pub fn into_body(&self, p: Vector2<f64>) -> f64 {
        (p - self.pivot_m).dot(&self.normal)
    }

    /// Whether `p` lies over the ruler's footprint on the paper.
    pub fn covers(&self, p: Vector2<f64>) -> bool {
        (-RULER_BEFORE_PIVOT_M..=RULER_LENGTH_M - RULER_BEFORE_PIVOT_M).contains(&self.along(p))
            && (0.0..=RULER_WIDTH_M).contains(&self.into_body(p))
    }
}

/// Where the pencil starts for every drawing condition (independent of the ruler: the model
/// must find the ruler by touching it), m.
pub fn drawing_start_m() -> Vector3<f64> {
    Vector3::new(
        DRAWING_PIVOT_B_M[0] + DRAWING_START_OFFSET_M[0],
        DRAWING_PIVOT_B_M[1] + DRAWING_START_OFFSET_M[1],
        DRAWING_PAPER_HEIGHT_M + DRAWING_START_OFFSET_M[2],
    )
}

/// One stroke of a letter template: a polyline drawn in order, pen down, m (x, y).
pub type Stroke = Vec<Vector2<f64>>;

/// The template strokes of `letter`, in stroke order, centred on [`WRITING_CENTRE_M`].
pub fn letter_strokes(letter: Letter) -> Vec<Stroke> {
    let c = Vector2::new(WRITING_CENTRE_M[0], WRITING_CENTRE_M[1]);
    let (h, w) = (LETTER_HEIGHT_M / 2.0, LETTER_WIDTH_M / 2.0);
    let p = |x: f64, y: f64| c + Vector2::new(x, y);
    match letter {
        Letter::A => vec![
            vec![p(0.0, h), p(-w, -h)],
            vec![p(0.0, h), p(w, -h)],
            vec![p(-0.5 * w, -0.15 * h), p(0.5 * w, -0.15 * h)],
        ],
        Letter::B => {
            let stem = -0.8 * w;
            let mut bowls = vec![p(stem, h)];
            // Upper bowl: centre (stem + 0.45w·…), radius h/2; lower bowl slightly wider.
            for (cy, r, xs) in [(h / 2.0, h / 2.0, 1.4 * w), (-h / 2.0, h / 2.0, 1.6 * w)] {
                let top = cy + r;
                bowls.push(p(stem + xs - r, top));
                for k in 0..=12 {
                    let a = std::f64::consts::FRAC_PI_2 - std::f64::consts::PI * k as f64 / 12.0;
                    bowls.push(p(stem + xs - r + r * a.cos(), cy + r * a.sin()));
                }
                bowls.push(p(stem, cy - r));
            }
            vec![vec![p(stem, h), p(stem, -h)], bowls]
        }
    }
}

/// Points a condition needs the slave to reach, with what each is.
pub fn key_points(c: &Condition) -> Vec<(&'static str, Vector3<f64>)> {
    let z = paper_height_m(c);
    match *c {
        Condition::Drawing {
            inclination_deg,
            line,
        } => {
            let r = Ruler::new(inclination_deg, line);
            let end = r.pivot_m + r.direction * DRAWING_STROKE_M;
            vec![
                ("the pencil's start", drawing_start_m()),
                ("the ruler pivot", Vector3::new(r.pivot_m.x, r.pivot_m.y, z)),
                (
                    "the end of the line along the ruler",
                    Vector3::new(end.x, end.y, z),
                ),
            ]
        }
        Condition::Erasing { .. } => {
            let band = ERASING_REVERSAL_BAND_M[1];
            vec![
                (
                    "the left reversal",
                    Vector3::new(-band, ERASING_LINE_Y_M, z),
                ),
                (
                    "the right reversal",
                    Vector3::new(band, ERASING_LINE_Y_M, z),
                ),
            ]
        }
        Condition::Writing { letter, .. } => letter_strokes(letter)
            .into_iter()
            .flatten()
            .map(|p| ("a point of the letter", Vector3::new(p.x, p.y, z)))
            .chain(std::iter::once((
                "the pen lifted above the letter",
                Vector3::new(WRITING_CENTRE_M[0], WRITING_CENTRE_M[1], z + 0.01),
            )))
            .collect(),
    }
}
