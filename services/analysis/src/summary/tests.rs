//! Summary tests, and the synthetic trials the plot tests draw as well.

use super::*;
use nalgebra::{Vector2, Vector3};
use shared::task::geometry::{self, letter_strokes};
use shared::task::ReferenceLine;

/// How far the synthetic master leads the slave, s.
pub(crate) const LEAD_S: f64 = 0.03;
/// Normal force the synthetic tool presses with, N.
const PRESS_N: f64 = 1.5;

/// Piecewise-linear tip path: (time s, point, pen down).
struct Waypoints(Vec<(f64, Vector3<f64>, bool)>);

impl Waypoints {
    fn at(&self, t: f64) -> (Vector3<f64>, bool) {
        let w = &self.0;
        let i = w.iter().position(|p| p.0 > t).unwrap_or(w.len());
        if i == 0 {
            return (w[0].1, w[0].2);
        }
        if i == w.len() {
            return (w[i - 1].1, false);
        }
        let (a, b) = (&w[i - 1], &w[i]);
        let s = (t - a.0) / (b.0 - a.0);
        (a.1 + (b.1 - a.1) * s, a.2 && b.2)
    }

    fn push(&mut self, dt: f64, p: Vector3<f64>, down: bool) {
        let t = self.0.last().map_or(0.0, |l| l.0) + dt;
        self.0.push((t, p, down));
    }
}

fn on(p: Vector2<f64>, z: f64) -> Vector3<f64> {
    Vector3::new(p.x, p.y, z)
}

/// Slave tip path and pen state of a plausible demonstration of `c` at time `t`.
fn path(c: &Condition, t: f64) -> (Vector3<f64>, bool) {
    let z = geometry::paper_height_m(c);
    match *c {
        Condition::Drawing {
            inclination_deg,
            line,
        } => {
            let r = Ruler::new(inclination_deg, line);
            let edge = |a: f64| r.pivot_m + r.direction * a - r.normal * 0.0005;
            let mut w = Waypoints(vec![(0.0, geometry::drawing_start_m(), false)]);
            w.push(0.4, on(edge(0.0), z + 0.004), false);
            w.push(0.2, on(edge(0.0), z), true);
            w.push(2.0, on(edge(0.066), z), true);
            w.push(0.3, on(edge(0.066), z + 0.01), false);
            w.at(t)
        }
        Condition::Erasing { .. } => {
            let y = geometry::ERASING_LINE_Y_M;
            if t < 0.5 {
                return (Vector3::new(0.0, y, z + 0.02 * (1.0 - t / 0.5)), false);
            }
            let x = 0.035 * (2.0 * std::f64::consts::PI * (t - 0.5) / 1.2).sin();
            (Vector3::new(x, y, z), true)
        }
        Condition::Writing { letter, .. } => {
            let mut w = Waypoints(vec![(
                0.0,
                on(Vector2::new(0.0, geometry::WRITING_CENTRE_M[1]), z + 0.01),
                false,
            )]);
            for _ in 0..4 {
                for s in letter_strokes(letter) {
                    w.push(0.25, on(s[0], z + 0.004), false);
                    w.push(0.05, on(s[0], z), true);
                    for pair in s.windows(2) {
                        w.push((pair[1] - pair[0]).norm() / 0.04, on(pair[1], z), true);
                    }
                    w.push(0.05, on(s[s.len() - 1], z + 0.004), false);
                }
            }
            w.at(t)
        }
    }
}

/// A synthetic trial of `seconds`: the master leads the slave by [`LEAD_S`], the slave
/// presses with [`PRESS_N`] ± 30 % while the pen is down and the master feels 95 % of it mirrored.
pub(crate) fn synthetic(c: &Condition, seconds: f64) -> (Vec<SampleRecord>, Vec<TraceRecord>) {
    let kin = TouchKinematics::TOUCH;
    let n = (seconds / CYCLE_S) as usize;
    let (mut samples, mut marks) = (Vec::with_capacity(n), Vec::new());
    let [paper_height_m, inclination_deg, line_shift_m] = dataset::condition_columns(c);
    for i in 0..n {
        let t = i as f64 * CYCLE_S;
        let (ps, down) = path(c, t);
        let (pm, _) = path(c, t + LEAD_S);
        let qs = kin.inverse(&ps).expect("synthetic path is reachable");
        let qm = kin.inverse(&pm).expect("synthetic path is reachable");
        let press = PRESS_N * (1.0 + 0.3 * (t * 9.0).sin());
        let force = Vector3::new(0.0, 0.0, if down { press } else { 0.0 });
        let ts = kin.tip_force_to_torque(&qs, &force);
        let ripple = 0.002 * (t * 37.0).sin();
        let cycle = 5000 + i as u64;
        samples.push(SampleRecord {
            cycle,
            time_s: t,
            theta_s1: qs[0],
            theta_s2: qs[1],
            theta_s3: qs[2],
            theta_m1: qm[0],
            theta_m2: qm[1],
            theta_m3: qm[2],
            tau_s1: ts[0],
            tau_s2: ts[1],
            tau_s3: ts[2],
            tau_m1: -0.95 * ts[0] + ripple,
            tau_m2: -0.95 * ts[1] + ripple,
            tau_m3: -0.95 * ts[2] + ripple,
            // Teleoperation: the slave's command is the master's response.
            theta_cmd1: qm[0],
            theta_cmd2: qm[1],
            theta_cmd3: qm[2],
            tau_cmd1: -0.95 * ts[0] + ripple,
            tau_cmd2: -0.95 * ts[1] + ripple,
            tau_cmd3: -0.95 * ts[2] + ripple,
            theta_pred1: f64::NAN,
            tip_s_x: ps.x,
            tip_s_y: ps.y,
            tip_s_z: ps.z,
            tip_m_x: pm.x,
            tip_m_y: pm.y,
            tip_m_z: pm.z,
            f_paper: force.z,
            marking: down as u32,
            paper_height_m,
            inclination_deg,
            line_shift_m,
            ..Default::default()
        });
        if down {
            marks.push(TraceRecord {
                cycle,
                x_m: ps.x,
                y_m: ps.y,
                z_m: ps.z,
                normal_force_n: press,
            });
        }
    }
    (samples, marks)
}

pub(crate) fn drawing() -> Condition {
    Condition::Drawing {
        inclination_deg: 20.0,
        line: ReferenceLine::B,
    }
}
pub(crate) fn erasing() -> Condition {
    Condition::Erasing {
        paper_height_m: 0.055,
    }
}
pub(crate) fn writing(letter: Letter) -> Condition {
    Condition::Writing {
        paper_height_m: 0.065,
        letter,
    }
}

#[test]
fn erasing_summary_measures_lead_mirroring_and_success() {
    let (s, m) = synthetic(&erasing(), 8.0);
    let sum = TrialSummary::compute(&s, &m, &erasing(), 7, "lockstep", 5).unwrap();
    assert_eq!((sum.task, sum.seed, sum.cycles), (Task::Erasing, 7, 8000));
    assert_eq!(sum.condition, "height=55");
    assert!((sum.duration_s - 8.0).abs() < 1e-9);
    let lead = sum.master_lead_s.unwrap();
    assert!((lead - LEAD_S).abs() <= 0.0015, "lead {lead}");
    assert!(sum.success, "{sum:#?}");
    let TaskMeasure::Erasing {
        reversals,
        kept_running,
        erased_fraction,
        ..
    } = sum.measure
    else {
        panic!("wrong measure {:?}", sum.measure)
    };
    assert!(reversals >= 12 && kept_running && erased_fraction == 1.0);
    let fm = &sum.force_mirror;
    assert!(fm.contact_cycles > 7000);
    // Joint 1 carries no torque from a vertical force, so its ratio is undefined.
    for j in 1..3 {
        let r = fm.residual_ratio[j].unwrap();
        assert!(r > 0.02 && r < 0.1, "joint {j}: {r}");
        assert!(fm.correlation[j].unwrap() > 0.99);
    }
    assert!(
        sum.sync_rms_rad.iter().any(|&e| e > 1e-3),
        "a leading master is out of sync"
    );
}

#[test]
fn drawing_and_writing_summaries_use_their_judges() {
    let (s, m) = synthetic(&drawing(), 3.0);
    let d = TrialSummary::compute(&s, &m, &drawing(), 1, "realtime", 5).unwrap();
    assert!(d.success, "{d:#?}");
    assert!(
        matches!(d.measure, TaskMeasure::Drawing { line_along_edge_m, .. } if line_along_edge_m > 0.06)
    );

    let c = writing(Letter::B);
    let (s, m) = synthetic(&c, 15.0);
    let w = TrialSummary::compute(&s, &m, &c, 1, "realtime", 4).unwrap();
    assert!(w.success, "{w:#?}");
    let w5 = TrialSummary::compute(&s, &m, &c, 1, "realtime", 5).unwrap();
    assert!(!w5.success, "four letters are not five");
    assert!(matches!(
        w5.measure,
        TaskMeasure::Writing {
            letters_correct_in_a_row: 4,
            first_failure: Some(_),
            ..
        }
    ));
}

#[test]
fn a_drawing_summary_says_where_the_pen_started_and_whether_it_went_onto_the_ruler() {
    let c = drawing();
    let (mut s, m) = synthetic(&c, 3.0);
    let d = TrialSummary::compute(&s, &m, &c, 1, "lockstep", 5).unwrap();
    let TaskMeasure::Drawing {
        start_across_edge_m,
        first_mark_s,
        over_ruler_before_ink,
        ..
    } = d.measure
    else {
        panic!("{d:#?}")
    };
    // The start lies 3 cm in front of the pivot: 3 cm × cos 20° on the open side.
    let expected = -0.03 * 20f64.to_radians().cos();
    assert!(
        (start_across_edge_m - expected).abs() < 1e-6,
        "{start_across_edge_m}"
    );
    // Down at the edge after 0.4 s of approach and 0.2 s of descent.
    assert!(
        (first_mark_s.unwrap() - 0.6).abs() < 0.01,
        "{first_mark_s:?}"
    );
    assert!(
        !over_ruler_before_ink,
        "the synthetic pen goes down beside the edge"
    );

    // The same trial, but its first 0.3 s spent above the ruler's body, 1 cm into it.
    let r = Ruler::new(20.0, ReferenceLine::B);
    let above = r.pivot_m + r.direction * 0.02 + r.normal * 0.01;
    let z = geometry::paper_height_m(&c) + 0.008;
    let q = TouchKinematics::TOUCH
        .inverse(&Vector3::new(above.x, above.y, z))
        .unwrap();
    for rec in s.iter_mut().take(300) {
        [rec.theta_s1, rec.theta_s2, rec.theta_s3] = q;
    }
    let d = TrialSummary::compute(&s, &m, &c, 1, "lockstep", 5).unwrap();
    assert!(
        matches!(d.measure, TaskMeasure::Drawing { over_ruler_before_ink: true, start_across_edge_m, .. }
            if (start_across_edge_m - 0.01).abs() < 1e-6),
        "{d:#?}"
    );
}

#[test]
fn json_is_flat_and_round_trips() {
    let dir = std::env::temp_dir().join(format!("bilateral-summary-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for c in [drawing(), erasing(), writing(Letter::A)] {
        let (s, m) = synthetic(&c, 3.0);
        let sum = TrialSummary::compute(&s, &m, &c, 3, "lockstep", 5).unwrap();
        let path = dir.join(format!("{}.json", c.task()));
        sum.write_json(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let key = match c.task() {
            Task::Drawing => "line_along_edge_m",
            Task::Erasing => "kept_running",
            Task::Writing => "letters_correct_in_a_row",
        };
        assert!(v.get(key).is_some() && v.get("success").is_some(), "{text}");
        assert_eq!(v["task"], c.task().to_string());
        let back: TrialSummary = serde_json::from_str(&text).unwrap();
        assert_eq!(back, sum);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn errors_are_explicit() {
    let e = TrialSummary::compute(&[], &[], &erasing(), 0, "x", 5).unwrap_err();
    assert!(matches!(e, SummaryError::NoSamples));
    let (s, m) = synthetic(&erasing(), 1.0);
    let sum = TrialSummary::compute(&s, &m, &erasing(), 0, "x", 5).unwrap();
    let e = sum
        .write_json("/nonexistent-folder/summary.json")
        .unwrap_err();
    assert!(
        e.to_string().contains("/nonexistent-folder/summary.json"),
        "{e}"
    );
}

#[test]
fn lead_is_signed() {
    let f = |t: f64| (t * 0.01).sin();
    let m: Vec<f64> = (0..3000).map(|i| f(i as f64)).collect();
    let s: Vec<f64> = (0..3000).map(|i| f(i as f64 - 40.0)).collect();
    assert_eq!(lead_cycles(&m, &s, 200), Some(40));
    assert_eq!(lead_cycles(&s, &m, 200), Some(-40));
    assert_eq!(lead_cycles(&[1.0; 100], &m[..100], 20), None);
}

/// An autonomous trial: nobody holds the master (it rests where it started), the model's
/// command leads the slave as the master did, a new prediction every 20 cycles.
pub(crate) fn autonomous(c: &Condition, seconds: f64) -> (Vec<SampleRecord>, Vec<TraceRecord>) {
    let (mut s, m) = synthetic(c, seconds);
    let rest = (s[0].theta_m(), s[0].tau_m());
    for (i, r) in s.iter_mut().enumerate() {
        r.mode = ControlMode::Autonomous as u32;
        (r.theta_pred1, r.theta_pred2, r.theta_pred3) = (r.theta_cmd1, r.theta_cmd2, r.theta_cmd3);
        (r.tau_pred1, r.tau_pred2, r.tau_pred3) = (r.tau_cmd1, r.tau_cmd2, r.tau_cmd3);
        r.model_steps = 1 + i as u64 / 20;
        [r.theta_m1, r.theta_m2, r.theta_m3] = rest.0;
        [r.tau_m1, r.tau_m2, r.tau_m3] = rest.1;
    }
    (s, m)
}

#[test]
fn an_autonomous_summary_is_about_the_model_not_the_idle_master() {
    let (s, m) = autonomous(&erasing(), 8.0);
    let sum = TrialSummary::compute(&s, &m, &erasing(), 7, "lockstep", 5).unwrap();
    assert_eq!(sum.command_source, CommandSource::Model);
    assert_eq!(sum.master_lead_s, None, "nobody holds the master");
    let lead = sum.command_lead_s.unwrap();
    assert!((lead - LEAD_S).abs() <= 0.0015, "command lead {lead}");
    // The same figures as the teleoperated trial whose master the model replays.
    let (ts, tm) = synthetic(&erasing(), 8.0);
    let teleop = TrialSummary::compute(&ts, &tm, &erasing(), 7, "lockstep", 5).unwrap();
    assert_eq!(teleop.command_source, CommandSource::Master);
    assert_eq!(teleop.command_lead_s, teleop.master_lead_s);
    assert_eq!(sum.sync_rms_rad, teleop.sync_rms_rad);
    assert_eq!(sum.force_mirror, teleop.force_mirror);
    let idle_master_rms = rms(s.iter().map(|r| r.theta_m1 - r.theta_s1));
    assert!(
        idle_master_rms > 3.0 * sum.sync_rms_rad[0],
        "{idle_master_rms} against {:?}",
        sum.sync_rms_rad
    );
    let model = sum.model.as_ref().unwrap();
    assert_eq!(model.predictions, 400);
    assert!(model
        .prediction_step_rms_rad
        .iter()
        .all(|v| *v > 0.0 && *v < 0.05));
    assert!(teleop.model.is_none());
    let json = serde_json::to_value(&sum).unwrap();
    assert_eq!(json["command_source"], "model");
    assert_eq!(json["model"]["predictions"], 400);
}

#[test]
fn a_recording_without_the_command_columns_falls_back_to_the_master() {
    let (mut s, m) = synthetic(&erasing(), 8.0);
    let with = TrialSummary::compute(&s, &m, &erasing(), 7, "lockstep", 5).unwrap();
    for r in &mut s {
        (r.theta_cmd1, r.theta_cmd2, r.theta_cmd3) = (f64::NAN, f64::NAN, f64::NAN);
        (r.tau_cmd1, r.tau_cmd2, r.tau_cmd3) = (f64::NAN, f64::NAN, f64::NAN);
    }
    let without = TrialSummary::compute(&s, &m, &erasing(), 7, "lockstep", 5).unwrap();
    assert_eq!(with, without);
}
