use super::*;
use nalgebra::Vector2;
use shared::task::geometry::{letter_strokes, DRAWING_SUCCESS_LENGTH_M};
use shared::task::{Letter, ReferenceLine};

/// Marks every `step_m` from `a` to `b` (both included), in consecutive cycles from `cycle`.
fn segment(a: Vector2<f64>, b: Vector2<f64>, step_m: f64, cycle: u64) -> Vec<TraceRecord> {
    let n = ((b - a).norm() / step_m).ceil().max(1.0) as usize;
    (0..=n)
        .map(|i| {
            let p = a + (b - a) * (i as f64 / n as f64);
            TraceRecord {
                cycle: cycle + i as u64,
                x_m: p.x,
                y_m: p.y,
                z_m: 0.05,
                normal_force_n: 1.0,
            }
        })
        .collect()
}

/// A polyline drawn pen-down from `cycle` on.
fn polyline(points: &[Vector2<f64>], cycle: u64) -> Vec<TraceRecord> {
    let mut out: Vec<TraceRecord> = Vec::new();
    for w in points.windows(2) {
        let c = out.last().map_or(cycle, |m| m.cycle + 1);
        let mut seg = segment(w[0], w[1], 0.0002, c);
        if !out.is_empty() {
            seg.remove(0);
            seg.iter_mut().for_each(|m| m.cycle -= 1);
        }
        out.extend(seg);
    }
    out
}

// ---------------------------------------------------------------------------- drawing

fn ruler() -> Ruler {
    Ruler::new(20.0, ReferenceLine::C)
}

/// A point `along` the edge and `into_body` across it.
fn at(r: &Ruler, along: f64, into_body: f64) -> Vector2<f64> {
    r.pivot_m + r.direction * along + r.normal * into_body
}

#[test]
fn a_line_drawn_against_the_edge_succeeds() {
    let r = ruler();
    let marks = segment(at(&r, 0.0, -0.0005), at(&r, 0.06, -0.0005), 0.0001, 0);
    let v = judge_drawing(&marks, &r);
    assert!(v.success, "{v:?}");
    assert!((v.line_along_edge_m - 0.061).abs() < 0.0015, "{v:?}");
    assert!((v.ink_length_m - 0.06).abs() < 1e-6, "{v:?}");
}

#[test]
fn a_line_beside_the_edge_or_too_short_fails() {
    let r = ruler();
    let beside = segment(at(&r, 0.0, -0.006), at(&r, 0.07, -0.006), 0.0001, 0);
    let v = judge_drawing(&beside, &r);
    assert!(!v.success && v.line_along_edge_m == 0.0, "{v:?}");
    assert!(v.ink_length_m > 0.069);

    let short = segment(at(&r, 0.0, -0.001), at(&r, 0.045, -0.001), 0.0001, 0);
    assert!(!judge_drawing(&short, &r).success);

    let under = segment(at(&r, 0.0, 0.002), at(&r, 0.07, 0.002), 0.0001, 0);
    assert!(
        !judge_drawing(&under, &r).success,
        "ink under the ruler body is impossible"
    );

    // On the edge line but past the ruler's end.
    let past = segment(at(&r, 0.125, -0.0005), at(&r, 0.19, -0.0005), 0.0001, 0);
    assert_eq!(judge_drawing(&past, &r).line_along_edge_m, 0.0);
}

#[test]
fn small_holes_are_bridged_but_a_real_gap_splits_the_line() {
    let r = ruler();
    let two = |gap: f64| {
        let mut m = segment(at(&r, 0.0, -0.0005), at(&r, 0.03, -0.0005), 0.0001, 0);
        m.extend(segment(
            at(&r, 0.03 + gap, -0.0005),
            at(&r, 0.055 + gap, -0.0005),
            0.0001,
            10_000,
        ));
        m
    };
    let bridged = judge_drawing(&two(0.0015), &r);
    assert!(bridged.success, "{bridged:?}");
    // The pen lift between the two pieces is not ink.
    assert!((bridged.ink_length_m - 0.055).abs() < 1e-6, "{bridged:?}");
    let split = judge_drawing(&two(0.004), &r);
    assert!(!split.success, "{split:?}");
    assert!(split.line_along_edge_m < DRAWING_SUCCESS_LENGTH_M);
}

#[test]
fn no_marks_is_no_line() {
    let v = judge_drawing(&[], &ruler());
    assert_eq!(
        (v.line_along_edge_m, v.ink_length_m, v.success),
        (0.0, 0.0, false)
    );
}

// ---------------------------------------------------------------------------- erasing

/// x(t) of a reciprocating eraser: `centre + amp·sin(2πt/period)` for `run_s`, then held.
fn sweep(amp: f64, centre: f64, period_s: f64, run_s: f64, total_s: f64) -> Vec<f64> {
    let n = (total_s / CYCLE_S) as usize;
    (0..n)
        .map(|i| {
            let t = (i as f64 * CYCLE_S).min(run_s);
            centre + amp * (2.0 * std::f64::consts::PI * t / period_s).sin()
        })
        .collect()
}

fn eraser_marks(x: &[f64]) -> Vec<TraceRecord> {
    x.iter()
        .enumerate()
        .map(|(i, &x)| TraceRecord {
            cycle: i as u64,
            x_m: x,
            y_m: geometry::ERASING_LINE_Y_M + 0.001,
            z_m: 0.055,
            normal_force_n: 1.5,
        })
        .collect()
}

#[test]
fn steady_reciprocation_in_the_band_succeeds() {
    let x = sweep(0.035, 0.0, 1.2, 8.0, 8.0);
    let v = judge_erasing(&x, 0, &eraser_marks(&x));
    assert!(v.success, "{v:?}");
    assert!(v.kept_running);
    assert_eq!(v.reversals.len(), 13, "{:?}", v.reversals);
    assert_eq!(v.reversals_in_band, 13);
    assert!(v.reversals.windows(2).all(|w| w[0].right != w[1].right));
    assert!((v.reversals[0].x_m - 0.035).abs() < 1e-6 && v.reversals[0].cycle == 300);
    assert_eq!(v.reversals_required, 4);
    assert_eq!(v.erased_fraction, 1.0);
}

#[test]
fn tremor_smaller_than_the_hysteresis_is_not_a_reversal() {
    let mut x = sweep(0.035, 0.0, 1.2, 8.0, 8.0);
    for (i, v) in x.iter_mut().enumerate() {
        *v += 0.002 * (i as f64 * 0.7).sin(); // ±2 mm at ~110 Hz
    }
    let v = judge_erasing(&x, 0, &[]);
    assert_eq!(v.reversals.len(), 13);
    assert!(v.success, "{v:?}");
    assert_eq!(v.erased_fraction, 0.0);
}

#[test]
fn strokes_too_short_or_too_long_miss_the_band() {
    let short = sweep(0.015, 0.0, 1.2, 8.0, 8.0);
    let v = judge_erasing(&short, 0, &[]);
    assert!(
        !v.success && v.kept_running && v.reversals_in_band == 0,
        "{v:?}"
    );
    let long = sweep(0.055, 0.0, 1.2, 8.0, 8.0);
    assert!(!judge_erasing(&long, 0, &[]).success);
}

#[test]
fn reciprocating_on_one_side_fails_the_alternation() {
    // Minima at +25 mm: |x| is inside the band but on the wrong side.
    let x = sweep(0.01, 0.035, 1.2, 8.0, 8.0);
    let v = judge_erasing(&x, 0, &[]);
    assert!(!v.success, "{v:?}");
    assert!(v.reversals_in_band < v.reversals.len());
}

#[test]
fn stopping_is_failure_even_after_good_reversals() {
    let x = sweep(0.035, 0.0, 1.2, 4.0, 8.0);
    let v = judge_erasing(&x, 0, &[]);
    assert!(!v.kept_running && !v.success, "{v:?}");
    assert_eq!(v.reversals_in_band, v.reversals.len());
    // Never moving at all is a stop too.
    assert!(!judge_erasing(&vec![0.0; 8000], 0, &[]).kept_running);
}

#[test]
fn too_slow_a_sweep_fails_on_count() {
    // Reversals at 1.9, 3.8, 5.7 s of a 7.5 s run: never still for 2 s, but 3 < 4 needed.
    let x: Vec<f64> = (0..7500)
        .map(|i| -0.035 * (2.0 * std::f64::consts::PI * i as f64 * CYCLE_S / 3.8).cos())
        .collect();
    let v = judge_erasing(&x, 0, &[]);
    assert!(v.kept_running, "{v:?}");
    assert_eq!((v.reversals.len(), v.reversals_required), (3, 4));
    assert!(!v.success);
}

#[test]
fn erased_fraction_counts_cells_under_the_eraser() {
    // Eraser only over x ≤ 0: cells up to x = +5 mm are covered → 35 of 60.
    let x: Vec<f64> = (0..=300).map(|i| -0.03 + i as f64 * 0.0001).collect();
    let f = erased_fraction(&eraser_marks(&x));
    assert!((f - 35.0 / 60.0).abs() < 1.5 / 60.0, "{f}");
    // Marks 6 mm off the line in y erase nothing of it.
    let mut off = eraser_marks(&x);
    off.iter_mut().for_each(|m| m.y_m += 0.005);
    assert_eq!(erased_fraction(&off), 0.0);
}

#[test]
fn required_reversals_follow_the_run_length() {
    assert_eq!(min_reversals(8.0), 4);
    assert_eq!(min_reversals(10.0), 6);
    assert_eq!(min_reversals(0.5), MIN_REVERSALS);
}

// ---------------------------------------------------------------------------- writing

/// `n` instances of `letter`, strokes 150 cycles apart, letters 500 cycles apart;
/// `edit(instance, stroke, points)` may change any stroke.
fn write_letters(
    letter: Letter,
    n: usize,
    mut edit: impl FnMut(usize, usize, &mut Vec<Vector2<f64>>),
) -> Vec<TraceRecord> {
    let mut marks: Vec<TraceRecord> = Vec::new();
    let mut cycle = 0;
    for k in 0..n {
        for (j, s) in letter_strokes(letter).into_iter().enumerate() {
            let mut pts = s.clone();
            edit(k, j, &mut pts);
            let m = polyline(&pts, cycle);
            cycle = m.last().map_or(cycle, |m| m.cycle) + 150;
            marks.extend(m);
        }
        cycle += 500;
    }
    marks
}

#[test]
fn five_clean_letters_succeed_for_both_letters() {
    for letter in [Letter::A, Letter::B] {
        let v = judge_writing(
            &write_letters(letter, 5, |_, _, _| {}),
            letter,
            VALIDATION_LETTERS,
        );
        assert_eq!(v.letters_attempted, 5, "{letter:?} {v:?}");
        assert_eq!(v.longest_correct_run, 5, "{letter:?} {v:?}");
        assert_eq!(v.letters_correct_anywhere, 5, "{letter:?} {v:?}");
        let strokes = 5 * letter_strokes(letter).len();
        assert_eq!(
            (v.strokes_in_order, v.stroke_pairs),
            (strokes - 1, strokes - 1)
        );
        assert!(v.success && v.first_failure.is_none(), "{v:?}");
    }
}

#[test]
fn the_stroke_order_is_read_whatever_the_precision() {
    // Five B's 5 mm to the right: every letter leaves its outline, the order is kept.
    let marks: Vec<TraceRecord> = write_letters(Letter::B, 5, |_, _, _| {})
        .into_iter()
        .map(|m| TraceRecord {
            x_m: m.x_m + 0.005,
            ..m
        })
        .collect();
    let v = judge_writing(&marks, Letter::B, VALIDATION_LETTERS);
    assert_eq!(v.longest_correct_run, 0, "{v:?}");
    assert_eq!((v.strokes_in_order, v.stroke_pairs), (9, 9), "{v:?}");
    // Stems again and again, well drawn: no pair in B's order.
    let stem = letter_strokes(Letter::B).remove(0);
    let mut stems = Vec::new();
    for k in 0..6u64 {
        stems.extend(polyline(&stem, k * 1000));
    }
    let v = judge_writing(&stems, Letter::B, VALIDATION_LETTERS);
    assert_eq!((v.strokes_in_order, v.stroke_pairs), (0, 5), "{v:?}");
}

#[test]
fn touch_down_dots_are_not_strokes() {
    let mut marks = write_letters(Letter::A, 4, |_, _, _| {});
    let last = marks.last().unwrap().cycle;
    let c = Vector2::new(0.0, 0.165);
    marks.extend(segment(c, c + Vector2::new(0.001, 0.0), 0.0002, last + 100));
    let v = judge_writing(&marks, Letter::A, DEMONSTRATION_LETTERS);
    assert!(v.success && v.letters_attempted == 4, "{v:?}");
}

#[test]
fn wrong_stroke_order_breaks_the_run_and_says_where() {
    let marks = write_letters(Letter::A, 5, |_, _, _| {});
    let mut strokes: Vec<Vec<TraceRecord>> = super::strokes(&marks)
        .into_iter()
        .map(<[_]>::to_vec)
        .collect();
    // Letter 3: crossbar first, then the two diagonals.
    let (a, b) = (strokes[6].clone(), strokes[8].clone());
    let (ca, cb) = (strokes[6][0].cycle, strokes[8][0].cycle);
    strokes[6] = b
        .iter()
        .map(|m| TraceRecord {
            cycle: m.cycle - cb + ca,
            ..*m
        })
        .collect();
    strokes[8] = a
        .iter()
        .map(|m| TraceRecord {
            cycle: m.cycle - ca + cb,
            ..*m
        })
        .collect();
    let v = judge_writing(&strokes.concat(), Letter::A, VALIDATION_LETTERS);
    assert_eq!(v.longest_correct_run, 2, "{v:?}");
    assert!(!v.success);
    let why = v.first_failure.unwrap();
    assert!(why.starts_with("letter 3, stroke 1 of 3: starts"), "{why}");
}

#[test]
fn an_extra_stroke_breaks_the_run_but_not_the_letters_counted_anywhere() {
    // A stray stem before letter 2 of five B's: every later stroke is out of place for the
    // verdict, but letters 2–5 are still correct letters.
    let mut marks = write_letters(Letter::B, 1, |_, _, _| {});
    let stem = letter_strokes(Letter::B).remove(0);
    let after = marks.last().unwrap().cycle + 300;
    let stray = polyline(&stem, after);
    let next = stray.last().unwrap().cycle + 300;
    marks.extend(stray);
    marks.extend(
        write_letters(Letter::B, 4, |_, _, _| {})
            .into_iter()
            .map(|m| TraceRecord {
                cycle: m.cycle + next,
                ..m
            }),
    );
    let v = judge_writing(&marks, Letter::B, VALIDATION_LETTERS);
    assert!(!v.success, "{v:?}");
    assert_eq!(v.longest_correct_run, 1, "{v:?}");
    assert_eq!(v.letters_correct_anywhere, 5, "{v:?}");
    // Stem, bowls, stem (stray), stem, bowls, …: one pair of the ten out of order.
    assert_eq!((v.strokes_in_order, v.stroke_pairs), (9, 10), "{v:?}");
}

#[test]
fn a_backwards_stroke_fails_on_its_start() {
    let marks = write_letters(Letter::B, 5, |k, j, p| {
        if k == 0 && j == 0 {
            p.reverse();
        }
    });
    let v = judge_writing(&marks, Letter::B, VALIDATION_LETTERS);
    assert_eq!(v.longest_correct_run, 4);
    assert!(!v.success);
    assert!(v
        .first_failure
        .unwrap()
        .contains("letter 1, stroke 1 of 2: starts"));
}

#[test]
fn ink_outside_the_outline_fails() {
    // Letter 2's crossbar bulges 6 mm downwards in the middle.
    let marks = write_letters(Letter::A, 5, |k, j, p| {
        if k == 1 && j == 2 {
            let mid = (p[0] + p[1]) / 2.0 - Vector2::new(0.0, 0.006);
            p.insert(1, mid);
        }
    });
    let v = judge_writing(&marks, Letter::A, 4);
    assert_eq!(v.longest_correct_run, 3, "{v:?}");
    assert!(v.first_failure.unwrap().contains("outside the outline"));
}

#[test]
fn a_stroke_that_stops_half_way_fails_on_coverage_or_end() {
    let marks = write_letters(Letter::A, 5, |k, j, p| {
        if k == 4 && j == 1 {
            // The right diagonal stops at 60 % of its length.
            p[1] = p[0] + (p[1] - p[0]) * 0.6;
        }
    });
    let v = judge_writing(&marks, Letter::A, 5);
    assert_eq!(v.longest_correct_run, 4);
    assert!(v
        .first_failure
        .unwrap()
        .contains("letter 5, stroke 2 of 3: ends"));
    // Coverage alone: B's stem drawn without a pen lift but jumping from 30 % to 70 % of it.
    let tpl = letter_strokes(Letter::B);
    let (a, b) = (tpl[0][0], tpl[0][1]);
    let mut marks = segment(a, a + (b - a) * 0.3, 0.0002, 0);
    let c = marks.last().unwrap().cycle + 1;
    marks.extend(segment(a + (b - a) * 0.7, b, 0.0002, c));
    marks.extend(polyline(&tpl[1], c + 1000));
    let v = judge_writing(&marks, Letter::B, 1);
    assert!(!v.success);
    let why = v.first_failure.unwrap();
    assert!(
        why.starts_with("letter 1, stroke 1 of 2: covers 6"),
        "{why}"
    );
}

#[test]
fn too_few_letters_and_an_unfinished_letter_are_explained() {
    let mut marks = write_letters(Letter::A, 4, |_, _, _| {});
    let v = judge_writing(&marks, Letter::A, VALIDATION_LETTERS);
    assert!(!v.success);
    assert!(v.first_failure.unwrap().contains("only 4 letter(s)"));
    let last = marks.last().unwrap().cycle;
    let first = letter_strokes(Letter::A).remove(0);
    marks.extend(polyline(&first, last + 300));
    let v = judge_writing(&marks, Letter::A, VALIDATION_LETTERS);
    assert_eq!((v.letters_attempted, v.longest_correct_run), (5, 4));
    assert!(v
        .first_failure
        .unwrap()
        .contains("letter 5: only 1 of 3 strokes"));
    assert!(judge_writing(&[], Letter::B, 1).first_failure.is_some());
}

#[test]
fn ink_inside_the_outline_counts_every_mark_whatever_the_order() {
    let on = write_letters(Letter::B, 2, |_, _, _| {});
    assert_eq!(writing::ink_inside_outline(&on, Letter::B), 1.0);
    assert_eq!(writing::ink_inside_outline(&[], Letter::B), 0.0);
    // Every stroke of the second letter moved 10 mm to the right: half the ink is outside.
    let half = write_letters(Letter::A, 2, |k, _, pts| {
        if k == 1 {
            pts.iter_mut().for_each(|p| p.x += 0.03);
        }
    });
    let f = writing::ink_inside_outline(&half, Letter::A);
    assert!((f - 0.5).abs() < 0.02, "{f}");
    // Much of the wrong letter lies outside (the two outlines share the box and the stem).
    let wrong = writing::ink_inside_outline(&on, Letter::A);
    assert!(wrong < 0.9, "{wrong}");
}
