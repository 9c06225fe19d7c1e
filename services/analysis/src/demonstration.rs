//! What a demonstration carries of the person's skill (the operator issue, and the paper's own
//! observations): how far the master **leads** the slave, and how much more the unrestrained
//! master **fluctuates** than the slave held by the paper and the ruler. Per trial from its
//! 1 ms samples, per set as medians and spreads (`bilateral teleop` prints them and writes
//! `demonstrations.json` beside `index.json`).
//!
//! Why these measures:
//! - *Lead*: the lag that best aligns the slave's tip velocity with the master's (normalised
//!   cross-correlation of the 3-D velocity, ±[`MAX_LAG_S`]). Velocity, not position: a steady
//!   master–slave offset (friction held against the soft position coupling) is no lead, but the
//!   slave starting and stopping after the master is.
//! - *Fluctuation*: RMS of the tip's 20 ms second difference `p(t+h) − 2p(t) + p(t−h)` while the
//!   tool is on the paper — the 20 ms model step is what a policy sees, and a second
//!   difference at that step is what it cannot predict from the two before. It also holds the
//!   planned acceleration, common to both robots, so the set reports beside it the RMS of the
//!   tip's deviation from its own centred 100 ms moving average (a high-pass with its corner
//!   near 5 Hz: tremor and force ripple pass it whole, a stroke's acceleration in part).
//! - *Fluctuation across the restraint*: the same second difference, only its components along
//!   what holds the slave — the paper's normal (vertical) and, drawing, the ruler's normal. This
//!   is the paper's observation made exact ("the master was not restrained by anything"):
//!   along its own motion the slave slides freely and follows the hand, so the whole-vector
//!   measure mixes in what no restraint can hold.

use crate::summary::TrialSummary;
use dataset::SampleRecord;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use shared::task::geometry::Ruler;
use shared::task::ReferenceLine;
use std::path::{Path, PathBuf};

/// Step of the fluctuation measure and of the policy, s.
pub const STEP_S: f64 = 0.02;
/// Largest lead or lag searched, s.
pub const MAX_LAG_S: f64 = 0.2;
/// Window of the moving average the high-frequency fluctuation is measured against, s.
pub const SMOOTHING_S: f64 = 0.1;
/// Paper force above which the tool counts as on the paper, N (as the trial summary's).
pub const ON_PAPER_N: f64 = crate::summary::CONTACT_FORCE_N;
/// How close to the ruler's edge the slave's tool centre must be to count as held by it, m:
/// the pencil's tip radius (0.5 mm) and 0.05 mm, so the tip touches the edge.
pub const AT_RULER_M: f64 = 0.00055;
/// Cycle length of the recordings, s.
const CYCLE_S: f64 = 0.001;

/// The measures of one demonstration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemonstrationStats {
    /// Lag that best aligns the slave's tip velocity with the master's, s; positive when the
    /// master moves first. `None` when a tip did not move.
    pub master_lead_s: Option<f64>,
    /// RMS of the master tip's 20 ms second difference on the paper, m.
    pub master_fluctuation_m: f64,
    /// The same of the slave tip, m.
    pub slave_fluctuation_m: f64,
    /// `master_fluctuation_m / slave_fluctuation_m`; `None` without contact.
    pub fluctuation_ratio: Option<f64>,
    /// RMS deviation of the master tip from its centred 100 ms moving average on the paper, m.
    pub master_high_frequency_m: f64,
    /// The same of the slave tip, m.
    pub slave_high_frequency_m: f64,
    /// `master_high_frequency_m / slave_high_frequency_m`; `None` without contact.
    pub high_frequency_ratio: Option<f64>,
    /// RMS of the master tip's 20 ms second difference across the restraint (paper normal,
    /// and ruler normal when drawing) on the paper, m.
    #[serde(default)]
    pub master_restrained_fluctuation_m: f64,
    /// The same of the slave tip, m.
    #[serde(default)]
    pub slave_restrained_fluctuation_m: f64,
    /// `master_restrained_fluctuation_m / slave_restrained_fluctuation_m`.
    #[serde(default)]
    pub restrained_fluctuation_ratio: Option<f64>,
    /// Cycles on the paper.
    pub on_paper_cycles: u64,
    /// Mean paper normal force on the paper, N.
    pub mean_paper_force_n: f64,
    /// Where the slave's tool started, m.
    pub start_m: [f64; 3],
}

impl DemonstrationStats {
    /// Measures one trial from its samples (simulator ground truth: tips and paper force).
    /// `None` when the samples hold no tip positions (a real driver's recording).
    pub fn compute(samples: &[SampleRecord]) -> Option<Self> {
        let master: Vec<[f64; 3]> = samples
            .iter()
            .map(|r| [r.tip_m_x, r.tip_m_y, r.tip_m_z])
            .collect();
        let slave: Vec<[f64; 3]> = samples
            .iter()
            .map(|r| [r.tip_s_x, r.tip_s_y, r.tip_s_z])
            .collect();
        let on_paper: Vec<bool> = samples.iter().map(|r| r.f_paper > ON_PAPER_N).collect();
        if master.is_empty()
            || master
                .iter()
                .chain(&slave)
                .flatten()
                .any(|v| !v.is_finite())
        {
            return None;
        }
        let h = (STEP_S / CYCLE_S).round() as usize;
        let w = (SMOOTHING_S / CYCLE_S).round() as usize;
        let (fm, fs) = (
            second_difference_rms(&master, &on_paper, h),
            second_difference_rms(&slave, &on_paper, h),
        );
        let (hm, hs) = (
            high_frequency_rms(&master, &on_paper, w),
            high_frequency_rms(&slave, &on_paper, w),
        );
        let ratio = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) if b > 0.0 => Some(a / b),
            _ => None,
        };
        // What holds the slave: the paper (vertical) while on it and, drawing, the ruler's
        // edge while the slave's tool is at it.
        let mut normals = vec![([0.0, 0.0, 1.0], on_paper.clone())];
        if let (Some(first), true) = (samples.first(), samples[0].inclination_deg.is_finite()) {
            let line = if first.line_shift_m < -1e-6 {
                ReferenceLine::A
            } else if first.line_shift_m > 1e-6 {
                ReferenceLine::C
            } else {
                ReferenceLine::B
            };
            let ruler = Ruler::new(first.inclination_deg, line);
            let at_ruler = slave
                .iter()
                .map(|q| ruler.into_body(Vector2::new(q[0], q[1])) > -AT_RULER_M)
                .collect();
            normals.push(([ruler.normal.x, ruler.normal.y, 0.0], at_ruler));
        }
        let (rm, rs) = (
            restrained_second_difference_rms(&master, &on_paper, h, &normals),
            restrained_second_difference_rms(&slave, &on_paper, h, &normals),
        );
        let contact: Vec<f64> = samples
            .iter()
            .filter(|r| r.f_paper > ON_PAPER_N)
            .map(|r| r.f_paper)
            .collect();
        Some(Self {
            master_lead_s: velocity_lead_cycles(
                &master,
                &slave,
                h / 2,
                (MAX_LAG_S / CYCLE_S).round() as usize,
            )
            .map(|l| l as f64 * CYCLE_S),
            master_fluctuation_m: fm.unwrap_or(0.0),
            slave_fluctuation_m: fs.unwrap_or(0.0),
            fluctuation_ratio: ratio(fm, fs),
            master_high_frequency_m: hm.unwrap_or(0.0),
            slave_high_frequency_m: hs.unwrap_or(0.0),
            high_frequency_ratio: ratio(hm, hs),
            master_restrained_fluctuation_m: rm.unwrap_or(0.0),
            slave_restrained_fluctuation_m: rs.unwrap_or(0.0),
            restrained_fluctuation_ratio: ratio(rm, rs),
            on_paper_cycles: contact.len() as u64,
            mean_paper_force_n: if contact.is_empty() {
                0.0
            } else {
                contact.iter().sum::<f64>() / contact.len() as f64
            },
            start_m: slave[0],
        })
    }
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm2(a: &[f64; 3]) -> f64 {
    a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
}

/// RMS of `square(t, d)` over the `t` where the tool is on the paper at `t − h`, `t` and
/// `t + h`, `d` being the second difference `p(t+h) − 2p(t) + p(t−h)`; `None` when there is
/// no such `t`.
fn second_difference_mean_square(
    p: &[[f64; 3]],
    on: &[bool],
    h: usize,
    square: impl Fn(usize, &[f64; 3]) -> f64,
) -> Option<f64> {
    let n = p.len().min(on.len());
    if h == 0 || n <= 2 * h {
        return None;
    }
    let (mut sum, mut count) = (0.0, 0usize);
    for t in h..n - h {
        if on[t - h] && on[t] && on[t + h] {
            let d = sub(&sub(&p[t + h], &p[t]), &sub(&p[t], &p[t - h]));
            sum += square(t, &d);
            count += 1;
        }
    }
    (count > 0).then(|| (sum / count as f64).sqrt())
}

/// RMS of `|p(t+h) − 2p(t) + p(t−h)|` over the `t` where the tool is on the paper at all three
/// instants; `None` when there is no such `t`.
pub fn second_difference_rms(p: &[[f64; 3]], on: &[bool], h: usize) -> Option<f64> {
    second_difference_mean_square(p, on, h, |_, d| norm2(d))
}

/// [`second_difference_rms`] of the components along unit vectors only, each counted where
/// its restraint holds: `normals[i]` at `t` when `holds[i][t]` (and on the paper at all three
/// instants). `None` when nothing is held anywhere.
pub fn restrained_second_difference_rms(
    p: &[[f64; 3]],
    on: &[bool],
    h: usize,
    normals: &[([f64; 3], Vec<bool>)],
) -> Option<f64> {
    second_difference_mean_square(p, on, h, |t, d| {
        normals
            .iter()
            .filter(|(_, holds)| holds[t - h] && holds[t] && holds[t + h])
            .map(|(u, _)| (d[0] * u[0] + d[1] * u[1] + d[2] * u[2]).powi(2))
            .sum()
    })
}

/// RMS of `|p(t) − mean(p over t ± w/2)|` over the `t` where the tool is on the paper across
/// the whole window; `None` when there is no such `t`.
pub fn high_frequency_rms(p: &[[f64; 3]], on: &[bool], w: usize) -> Option<f64> {
    let n = p.len().min(on.len());
    let half = w / 2;
    if half == 0 || n <= 2 * half {
        return None;
    }
    // Prefix sums of positions and of off-paper cycles make each window O(1).
    let mut pos = vec![[0.0; 3]; n + 1];
    let mut off = vec![0usize; n + 1];
    for t in 0..n {
        for k in 0..3 {
            pos[t + 1][k] = pos[t][k] + p[t][k];
        }
        off[t + 1] = off[t] + usize::from(!on[t]);
    }
    let (mut sum, mut count) = (0.0, 0usize);
    let len = (2 * half + 1) as f64;
    for (t, here) in p.iter().enumerate().take(n - half).skip(half) {
        let (a, b) = (t - half, t + half + 1);
        if off[b] - off[a] > 0 {
            continue;
        }
        let mean = [0, 1, 2].map(|k| (pos[b][k] - pos[a][k]) / len);
        sum += norm2(&sub(here, &mean));
        count += 1;
    }
    (count > 0).then(|| (sum / count as f64).sqrt())
}

/// Lag in cycles (|lag| ≤ `max_lag`) maximising the normalised cross-correlation of the tip
/// velocities (central differences over ±`half` cycles, the three axes together):
/// `corr(v_master[t], v_slave[t + lag])`; positive means the slave follows the master. `None`
/// when a velocity is zero throughout.
pub fn velocity_lead_cycles(
    master: &[[f64; 3]],
    slave: &[[f64; 3]],
    half: usize,
    max_lag: usize,
) -> Option<i64> {
    let half = half.max(1);
    let n = master.len().min(slave.len());
    if n <= 2 * half + 2 {
        return None;
    }
    let velocity = |p: &[[f64; 3]]| -> Vec<[f64; 3]> {
        (half..n - half)
            .map(|t| sub(&p[t + half], &p[t - half]))
            .collect()
    };
    crate::summary::best_lag(&velocity(master), &velocity(slave), max_lag)
}

/// Median of the finite values; `None` when there are none.
pub fn median(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let k = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[k]
    } else {
        0.5 * (v[k - 1] + v[k])
    })
}

/// Population standard deviation; `None` for fewer than two values.
fn spread(values: &[f64]) -> Option<f64> {
    (values.len() >= 2).then(|| {
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / values.len() as f64).sqrt()
    })
}

/// The measures of one condition's demonstrations, or of a whole set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupStats {
    /// The condition (`key=value`), or `all`.
    pub condition: String,
    /// Trials measured.
    pub trials: usize,
    /// Median master lead, s.
    pub median_master_lead_s: Option<f64>,
    /// Smallest and largest master lead, s.
    pub master_lead_range_s: Option<[f64; 2]>,
    /// Median master / slave fluctuation ratio (20 ms second difference on the paper).
    pub median_fluctuation_ratio: Option<f64>,
    /// Median master / slave high-frequency ratio (deviation from the 100 ms average).
    pub median_high_frequency_ratio: Option<f64>,
    /// Median master / slave fluctuation ratio across the restraint (paper and ruler normals).
    pub median_restrained_fluctuation_ratio: Option<f64>,
    /// Median master and slave fluctuation, m.
    pub median_fluctuation_m: [Option<f64>; 2],
    /// Standard deviation across trials of the slave's start, per horizontal axis, m.
    pub start_spread_m: Option<[f64; 2]>,
    /// Mean and standard deviation across trials of the mean paper force, N.
    pub paper_force_n: Option<[f64; 2]>,
}

impl GroupStats {
    /// Summarises `stats` under the name `condition`.
    pub fn of(condition: &str, stats: &[DemonstrationStats]) -> Self {
        let leads: Vec<f64> = stats.iter().filter_map(|s| s.master_lead_s).collect();
        let xs: Vec<f64> = stats.iter().map(|s| s.start_m[0]).collect();
        let ys: Vec<f64> = stats.iter().map(|s| s.start_m[1]).collect();
        let forces: Vec<f64> = stats
            .iter()
            .filter(|s| s.on_paper_cycles > 0)
            .map(|s| s.mean_paper_force_n)
            .collect();
        Self {
            condition: condition.to_string(),
            trials: stats.len(),
            median_master_lead_s: median(leads.iter().copied()),
            master_lead_range_s: (!leads.is_empty()).then(|| {
                [
                    leads.iter().copied().fold(f64::INFINITY, f64::min),
                    leads.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                ]
            }),
            median_fluctuation_ratio: median(stats.iter().filter_map(|s| s.fluctuation_ratio)),
            median_high_frequency_ratio: median(
                stats.iter().filter_map(|s| s.high_frequency_ratio),
            ),
            median_restrained_fluctuation_ratio: median(
                stats.iter().filter_map(|s| s.restrained_fluctuation_ratio),
            ),
            median_fluctuation_m: [
                median(stats.iter().map(|s| s.master_fluctuation_m)),
                median(stats.iter().map(|s| s.slave_fluctuation_m)),
            ],
            start_spread_m: spread(&xs).zip(spread(&ys)).map(|(x, y)| [x, y]),
            paper_force_n: spread(&forces)
                .map(|sd| [forces.iter().sum::<f64>() / forces.len() as f64, sd]),
        }
    }

    /// One line for the console.
    pub fn line(&self) -> String {
        let ms = |v: Option<f64>| v.map_or("–".into(), |v| format!("{:+.0} ms", v * 1e3));
        let x = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.2}"));
        let range = self.master_lead_range_s.map_or(String::new(), |[a, b]| {
            format!(" ({:+.0} … {:+.0})", a * 1e3, b * 1e3)
        });
        let start = self.start_spread_m.map_or("–".into(), |[a, b]| {
            format!("±{:.1}/{:.1} mm", a * 1e3, b * 1e3)
        });
        let force = self
            .paper_force_n
            .map_or("–".into(), |[m, s]| format!("{m:.2} ± {s:.2} N"));
        format!(
            "{}: {} trials, master lead {}{}, fluctuation master/slave {} (across the restraint {}, above 5 Hz {}), start spread {}, paper force {}",
            self.condition,
            self.trials,
            ms(self.median_master_lead_s),
            range,
            x(self.median_fluctuation_ratio),
            x(self.median_restrained_fluctuation_ratio),
            x(self.median_high_frequency_ratio),
            start,
            force
        )
    }
}

/// Why a set's demonstration statistics could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SetStatisticsError {
    /// A trial's summary could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The summary.json.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A trial's summary is not a summary.
    #[error("cannot parse {path}: {source}")]
    Parse {
        /// The summary.json.
        path: PathBuf,
        /// What serde reported.
        source: serde_json::Error,
    },
    /// demonstrations.json could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// What a set's demonstrations carry of the person, per condition and over all, from the
/// summary.json of each of `trials` (folder names under `out`); written to
/// `out/demonstrations.json`. Trials without demonstration figures (autonomous runs, real
/// drivers) are left out; an empty list means none had any.
pub fn write_set_statistics(
    out: &Path,
    trials: &[String],
) -> Result<Vec<GroupStats>, SetStatisticsError> {
    let mut by_condition: Vec<(String, Vec<DemonstrationStats>)> = Vec::new();
    let mut all = Vec::new();
    for name in trials {
        let path = out.join(name).join("summary.json");
        let text = std::fs::read_to_string(&path).map_err(|source| SetStatisticsError::Read {
            path: path.clone(),
            source,
        })?;
        let s: TrialSummary = serde_json::from_str(&text)
            .map_err(|source| SetStatisticsError::Parse { path, source })?;
        let Some(d) = s.demonstration else { continue };
        match by_condition.iter_mut().find(|(c, _)| *c == s.condition) {
            Some((_, v)) => v.push(d),
            None => by_condition.push((s.condition.clone(), vec![d])),
        }
        all.push(d);
    }
    let mut groups: Vec<GroupStats> = by_condition
        .iter()
        .map(|(c, v)| GroupStats::of(c, v))
        .collect();
    if !all.is_empty() {
        groups.push(GroupStats::of("all", &all));
    }
    let path = out.join("demonstrations.json");
    let json = serde_json::json!({
        "what": "per condition and over all trials: the master's lead over the slave (tip velocity cross-correlation), master/slave fluctuation on the paper (RMS of the tip's 20 ms second difference, whole vector and across the restraint, and of its deviation from a centred 100 ms average), the spread of starts and of the paper force; see services/analysis/src/demonstration.rs and docs/results/demonstrations.md",
        "groups": groups,
    });
    let mut text = serde_json::to_string_pretty(&json).unwrap_or_default();
    text.push('\n');
    std::fs::write(&path, text).map_err(|source| SetStatisticsError::Write { path, source })?;
    Ok(groups)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(n: usize, f: impl Fn(f64) -> [f64; 3]) -> Vec<[f64; 3]> {
        (0..n).map(|t| f(t as f64 * CYCLE_S)).collect()
    }

    fn bell(t: f64) -> f64 {
        // A smooth 1 s stroke from 0.5 s on.
        let tau = ((t - 0.5) / 1.0).clamp(0.0, 1.0);
        0.05 * tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)
    }

    #[test]
    fn a_slave_that_follows_late_gives_a_positive_lead() {
        let master = path(3000, |t| [bell(t), 0.5 * bell(t), 0.0]);
        let slave = path(3000, |t| [bell(t - 0.04), 0.5 * bell(t - 0.04), 0.0]);
        let lead = velocity_lead_cycles(&master, &slave, 10, 200).unwrap();
        assert_eq!(lead, 40);
        assert_eq!(velocity_lead_cycles(&slave, &master, 10, 200).unwrap(), -40);
    }

    #[test]
    fn a_constant_offset_is_no_lead() {
        let master = path(3000, |t| [bell(t) + 0.01, 0.0, 0.0]);
        let slave = path(3000, |t| [bell(t), 0.0, 0.0]);
        assert_eq!(velocity_lead_cycles(&master, &slave, 10, 200), Some(0));
        let still = path(3000, |_| [0.0; 3]);
        assert_eq!(velocity_lead_cycles(&still, &slave, 10, 200), None);
    }

    #[test]
    fn tremor_shows_in_both_fluctuation_measures_and_the_plan_only_in_one() {
        let on = vec![true; 3000];
        let tremor = |t: f64| 50e-6 * (std::f64::consts::TAU * 10.0 * t).sin();
        let plan = path(3000, |t| [bell(t), 0.0, 0.0]);
        let shaky = path(3000, |t| [bell(t) + tremor(t), 0.0, 0.0]);
        // 20 ms second difference of a 10 Hz sine of amplitude A: A·(2 − 2 cos 72°)/√2 RMS.
        let expected = 50e-6 * (2.0 - 2.0 * 72f64.to_radians().cos()) / 2f64.sqrt();
        let plain = second_difference_rms(&plan, &on, 20).unwrap();
        let with = second_difference_rms(&shaky, &on, 20).unwrap();
        assert!(((with * with - plain * plain).sqrt() - expected).abs() < 0.1 * expected);
        // The moving-average residual passes a 10 Hz tremor almost whole (RMS A/√2, here
        // across the stroke so that the two add as squares).
        let across = path(3000, |t| [bell(t), tremor(t), 0.0]);
        let smooth = high_frequency_rms(&plan, &on, 100).unwrap();
        let both = high_frequency_rms(&across, &on, 100).unwrap();
        let added = (both * both - smooth * smooth).sqrt();
        assert!((added - 50e-6 / 2f64.sqrt()).abs() < 0.1 * 50e-6, "{added}");
        // Across the restraint only what crosses it counts.
        let normals = [([0.0, 1.0, 0.0], on.clone())];
        let r = restrained_second_difference_rms(&across, &on, 20, &normals).unwrap();
        assert!((r - expected).abs() < 0.05 * expected);
        assert!(restrained_second_difference_rms(&shaky, &on, 20, &normals).unwrap() < 1e-12);
        // Nothing counts off the paper.
        let off = vec![false; 3000];
        assert_eq!(second_difference_rms(&shaky, &off, 20), None);
        assert_eq!(high_frequency_rms(&shaky, &off, 100), None);
    }

    #[test]
    fn group_medians_and_spreads() {
        let one = |lead: f64, ratio: f64, x: f64| DemonstrationStats {
            master_lead_s: Some(lead),
            master_fluctuation_m: ratio,
            slave_fluctuation_m: 1.0,
            fluctuation_ratio: Some(ratio),
            master_high_frequency_m: 0.0,
            slave_high_frequency_m: 0.0,
            high_frequency_ratio: None,
            master_restrained_fluctuation_m: 0.0,
            slave_restrained_fluctuation_m: 0.0,
            restrained_fluctuation_ratio: Some(5.0),
            on_paper_cycles: 10,
            mean_paper_force_n: 1.0,
            start_m: [x, 0.0, 0.0],
        };
        let g = GroupStats::of(
            "all",
            &[
                one(0.01, 1.0, 0.0),
                one(0.03, 2.0, 0.002),
                one(0.02, 3.0, 0.004),
            ],
        );
        assert_eq!(g.median_master_lead_s, Some(0.02));
        assert_eq!(g.master_lead_range_s, Some([0.01, 0.03]));
        assert_eq!(g.median_fluctuation_ratio, Some(2.0));
        assert_eq!(g.median_restrained_fluctuation_ratio, Some(5.0));
        assert!((g.start_spread_m.unwrap()[0] - (8e-6f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(g.paper_force_n, Some([1.0, 0.0]));
        assert!(g.line().contains("+20 ms (+10 … +30)"), "{}", g.line());
    }
}
