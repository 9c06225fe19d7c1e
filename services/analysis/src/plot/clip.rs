//! Clipping in data coordinates. plotters clamps each point that falls outside the plot to
//! its border, which bends lines and polygons that leave the view; clipping first keeps their
//! directions true.

/// The view rectangle `(x0, x1, y0, y1)`.
pub(crate) type View = (f64, f64, f64, f64);

/// Whether `p` lies in `v`.
pub(crate) fn inside(p: (f64, f64), v: View) -> bool {
    p.0 >= v.0 && p.0 <= v.1 && p.1 >= v.2 && p.1 <= v.3
}

/// The part of segment `a`–`b` inside `v` (Liang–Barsky), if any.
fn clip_segment(a: (f64, f64), b: (f64, f64), v: View) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - v.0),
        (dx, v.1 - a.0),
        (-dy, a.1 - v.2),
        (dy, v.3 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

/// The pieces of a polyline inside `v`.
pub(crate) fn polyline(points: &[(f64, f64)], v: View) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    if let [only] = points {
        if inside(*only, v) {
            out.push(vec![*only]);
        }
    }
    for w in points.windows(2) {
        match clip_segment(w[0], w[1], v) {
            Some((a, b)) => {
                if current.last() != Some(&a) {
                    if current.len() > 1 {
                        out.push(std::mem::take(&mut current));
                    }
                    current.clear();
                    current.push(a);
                }
                current.push(b);
            }
            None => {
                if current.len() > 1 {
                    out.push(std::mem::take(&mut current));
                }
                current.clear();
            }
        }
    }
    if current.len() > 1 {
        out.push(current);
    }
    out
}

/// A convex or concave polygon clipped to `v` (Sutherland–Hodgman).
pub(crate) fn polygon(points: &[(f64, f64)], v: View) -> Vec<(f64, f64)> {
    type Edge = fn((f64, f64), View) -> f64;
    // Signed distance inside each edge (≥ 0 is inside).
    let edges: [Edge; 4] = [
        |p, v| p.0 - v.0,
        |p, v| v.1 - p.0,
        |p, v| p.1 - v.2,
        |p, v| v.3 - p.1,
    ];
    let mut poly = points.to_vec();
    for d in edges {
        let input = std::mem::take(&mut poly);
        for (i, &cur) in input.iter().enumerate() {
            let prev = input[(i + input.len() - 1) % input.len()];
            let (dc, dp) = (d(cur, v), d(prev, v));
            if (dc >= 0.0) != (dp >= 0.0) {
                let t = dp / (dp - dc);
                poly.push((prev.0 + t * (cur.0 - prev.0), prev.1 + t * (cur.1 - prev.1)));
            }
            if dc >= 0.0 {
                poly.push(cur);
            }
        }
    }
    poly
}

#[cfg(test)]
mod tests {
    use super::*;

    const V: View = (0.0, 10.0, 0.0, 10.0);

    #[test]
    fn lines_keep_their_direction_when_clipped() {
        let pieces = polyline(&[(-5.0, 5.0), (15.0, 15.0)], V);
        assert_eq!(pieces, vec![vec![(0.0, 7.5), (5.0, 10.0)]]);
        // Leaving and re-entering the view gives two pieces.
        let pieces = polyline(&[(1.0, 1.0), (1.0, 20.0), (2.0, 20.0), (2.0, 1.0)], V);
        assert_eq!(pieces.len(), 2);
        assert!(polyline(&[(-1.0, -1.0), (-2.0, 20.0)], V).is_empty());
    }

    #[test]
    fn polygons_are_cut_at_the_border() {
        let p = polygon(&[(-5.0, 2.0), (5.0, 2.0), (5.0, 4.0), (-5.0, 4.0)], V);
        assert!(p.iter().all(|q| inside(*q, V)));
        assert!(p.contains(&(0.0, 2.0)) && p.contains(&(5.0, 4.0)));
        assert!(polygon(&[(20.0, 20.0), (30.0, 20.0), (30.0, 30.0)], V).is_empty());
    }
}
