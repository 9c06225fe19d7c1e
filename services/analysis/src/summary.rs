//! The summary of one trial: what happened (how the slave tracked its command under the 4ch
//! law — the master in teleoperation, the model autonomously — in position and force, and how
//! far the command leads the slave) and whether the task succeeded by the judges of
//! `analysis::judge`. Written as pretty JSON next to the trial's dataset, so a batch of
//! trials can be tabulated without reading the samples again.

use crate::demonstration::DemonstrationStats;
use crate::judge::{self, CYCLE_S};
use dataset::{SampleRecord, TraceRecord};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use shared::kinematics::TouchKinematics;
use shared::msg::{ControlMode, FaultFlags};
use shared::task::geometry::Ruler;
use shared::task::{Condition, Letter, Task};
use std::path::{Path, PathBuf};

/// Paper normal force above which the slave counts as in contact, N: above the contact
/// model's chatter, well below the ~1 N the demonstrations press with.
pub const CONTACT_FORCE_N: f64 = 0.2;
/// Largest lead or lag searched between master and slave, s. The operator's delay
/// compensation is tens of ms; 200 ms is far beyond it and still short of a stroke period.
pub const MAX_LEAD_S: f64 = 0.2;

/// Why a summary could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum SummaryError {
    /// There are no samples to summarise.
    #[error("the trial has no samples")]
    NoSamples,
    /// The JSON could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The summary could not be serialised (should not happen).
    #[error("cannot serialise the summary for {path}: {source}")]
    Serialise {
        /// The file.
        path: PathBuf,
        /// The serde error.
        source: serde_json::Error,
    },
}

/// How well the master's reaction force mirrors the slave's during contact (the 4ch law's
/// force target is τm + τs = 0). `None` where it cannot be computed (no contact, or no slave
/// force on that joint).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ForceMirror {
    /// Cycles with paper force above [`CONTACT_FORCE_N`].
    pub contact_cycles: u64,
    /// RMS(τm + τs) / RMS(τs) during contact, per joint: 0 is a perfect mirror, 1 is no
    /// better than the master feeling nothing.
    pub residual_ratio: [Option<f64>; 3],
    /// Correlation of τm with −τs during contact, per joint: 1 is a perfect mirror.
    pub correlation: [Option<f64>; 3],
}

/// The task's own measures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TaskMeasure {
    /// Drawing: the line along the ruler.
    Drawing {
        /// All ink, m.
        ink_length_m: f64,
        /// Longest line along the ruler edge, m.
        line_along_edge_m: f64,
        /// Where the slave's tool tip starts, across the ruler's edge line, m: negative on
        /// the open side (the paper), positive over the ruler's body. At steep inclinations
        /// the edge passes close to the start, and a pen that moves before it is down crosses
        /// onto the ruler ([`over_ruler_before_ink`](TaskMeasure::Drawing)).
        #[serde(default)]
        start_across_edge_m: f64,
        /// Time of the first mark on the paper since the start of the trial, s; `None` without
        /// ink.
        #[serde(default)]
        first_mark_s: Option<f64>,
        /// The tip passed over the ruler's body before its first mark on the paper (or, without
        /// ink, at all): the pen went onto the ruler rather than down beside it.
        #[serde(default)]
        over_ruler_before_ink: bool,
    },
    /// Erasing: the reciprocating motion.
    Erasing {
        /// Fraction of the line under the eraser at least once.
        erased_fraction: f64,
        /// Number of reversals.
        reversals: usize,
        /// Reversals in the success band of their side.
        reversals_in_band: usize,
        /// Reversals the run length requires.
        reversals_required: usize,
        /// No stop longer than the judge's timeout.
        kept_running: bool,
        /// Tip x of every reversal, m.
        reversal_x_m: Vec<f64>,
        /// Time of every reversal since the start of the trial, s.
        reversal_time_s: Vec<f64>,
    },
    /// Writing: the letters.
    Writing {
        /// The letter written.
        letter: Letter,
        /// Correct letters needed in a row.
        letters_required: usize,
        /// Longest run of correct letters.
        letters_correct_in_a_row: usize,
        /// Letter instances found.
        letters_attempted: usize,
        /// Why the first wrong letter was wrong.
        first_failure: Option<String>,
        /// Correct letters wherever they begin (`WritingVerdict::letters_correct_anywhere`).
        #[serde(default)]
        letters_correct_anywhere: usize,
        /// Consecutive stroke pairs in the template's order (`WritingVerdict::strokes_in_order`).
        #[serde(default)]
        strokes_in_order: usize,
        /// Consecutive stroke pairs (`WritingVerdict::stroke_pairs`).
        #[serde(default)]
        stroke_pairs: usize,
        /// Fraction of the ink inside the letter's outline (`judge::writing::ink_inside_outline`).
        #[serde(default)]
        ink_inside_outline: f64,
    },
}

/// Who gave the slave its command: the figures of a trial are about that.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandSource {
    /// Teleoperation: the master's response (the person's motion and force).
    #[default]
    Master,
    /// Autonomous operation: the model's predictions.
    Model,
}

/// What the model did in an autonomous trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelFigures {
    /// 20 ms predictions taken by the controller.
    pub predictions: u64,
    /// RMS of the change of θ between successive predictions per joint, rad: how much the
    /// command steps every 20 ms (the slave sees these as steps unless `--interpolate`).
    pub prediction_step_rms_rad: [f64; 3],
    /// Range of the predicted τ per joint over the trial, N·m (min, max).
    pub predicted_tau_range_nm: [(f64, f64); 3],
}

impl ModelFigures {
    /// `None` when no prediction was recorded (teleoperation, or a recording from before the
    /// predictions were recorded).
    fn compute(samples: &[SampleRecord]) -> Option<Self> {
        let steps: Vec<&SampleRecord> = SampleRecord::prediction_rows(samples)
            .filter(|r| r.theta_pred1.is_finite())
            .collect();
        let last = steps.last()?;
        let (pred_theta, pred_tau) = (SampleRecord::theta_pred, SampleRecord::tau_pred);
        Some(Self {
            predictions: last.model_steps,
            prediction_step_rms_rad: [0, 1, 2].map(|j| {
                rms(steps
                    .windows(2)
                    .map(|w| pred_theta(w[1])[j] - pred_theta(w[0])[j]))
            }),
            predicted_tau_range_nm: [0, 1, 2].map(|j| {
                steps
                    .iter()
                    .map(|r| pred_tau(r)[j])
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        (lo.min(v), hi.max(v))
                    })
            }),
        })
    }
}

/// Everything a person or a table needs to know about one trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialSummary {
    /// The task.
    pub task: Task,
    /// The condition, as `key=value`.
    pub condition: String,
    /// Seed of the simulated operator / noise.
    pub seed: u64,
    /// Name of the clock that paced the trial (realtime or lockstep).
    pub clock: String,
    /// Control cycles recorded.
    pub cycles: u64,
    /// Length of the trial, s.
    pub duration_s: f64,
    /// Who commanded the slave: the master (teleoperation) or the model (autonomous).
    #[serde(default)]
    pub command_source: CommandSource,
    /// RMS of θcmd − θs per joint, rad: how closely the slave tracked its command in position
    /// (the command is the master's response in teleoperation: master–slave synchronisation).
    pub sync_rms_rad: [f64; 3],
    /// RMS of τcmd + τs per joint, N·m: the force law's residual over the whole trial (τm + τs
    /// in teleoperation).
    pub force_sum_rms_nm: [f64; 3],
    /// Force mirroring during contact (τcmd against −τs).
    pub force_mirror: ForceMirror,
    /// Lag (within ±[`MAX_LEAD_S`]) that best aligns slave tip x with the master's tip x, s;
    /// positive when the master moves first. Teleoperation only (`None` in autonomous runs,
    /// whose master nobody holds), and `None` if the tip did not move.
    pub master_lead_s: Option<f64>,
    /// The same lag against the command's tip x (the master's in teleoperation, the model's
    /// command autonomously), s; positive when the command moves first.
    #[serde(default)]
    pub command_lead_s: Option<f64>,
    /// What the model did: autonomous runs only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<ModelFigures>,
    /// Every fault bit the controller raised during the trial (`FaultFlags`, OR over the
    /// samples; 0 = none).
    #[serde(default)]
    pub faults: u32,
    /// When the controller entered safe stop, s from the start; `None` if it never did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safe_stop_s: Option<f64>,
    /// Why, in words: the fault bits of the first safe-stop cycle (`None` without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safe_stop_reason: Option<String>,
    /// What the demonstration carries of the person (master lead, fluctuation on the
    /// paper): teleoperation only, `None` for autonomous runs and real drivers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub demonstration: Option<DemonstrationStats>,
    /// The judge's verdict.
    pub success: bool,
    /// The task's measures (flattened into the JSON object).
    #[serde(flatten)]
    pub measure: TaskMeasure,
}

/// RMS of the finite values of `v` (0 when there are none).
fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v
        .filter(|x| x.is_finite())
        .fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        0.0
    } else {
        (s / n as f64).sqrt()
    }
}

/// Pearson correlation of two equally long series; `None` if either is constant.
fn correlation(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len().min(b.len());
    if n < 2 {
        return None;
    }
    let (ma, mb) = (
        a[..n].iter().sum::<f64>() / n as f64,
        b[..n].iter().sum::<f64>() / n as f64,
    );
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a[..n].iter().zip(&b[..n]) {
        let (dx, dy) = (x - ma, y - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    let d = (saa * sbb).sqrt();
    (d > 1e-300 && d.is_finite()).then(|| sab / d)
}

/// Lag in cycles (|lag| ≤ `max_lag`) maximising corr(master[t], slave[t + lag]); positive
/// means the slave follows the master. `None` when a signal is flat.
pub fn lead_cycles(master: &[f64], slave: &[f64], max_lag: usize) -> Option<i64> {
    let as_rows = |v: &[f64]| v.iter().map(|x| [*x]).collect::<Vec<[f64; 1]>>();
    best_lag(&as_rows(master), &as_rows(slave), max_lag)
}

/// Lag in cycles (|lag| ≤ `max_lag`) maximising the Pearson correlation of `a[t]` and
/// `b[t + lag]` over their overlap, the `D` components pooled (centred on each component's
/// own mean over the overlap); the first of equal maxima wins. `None` when no lag has a
/// non-flat overlap. The means and squares of every overlap come from prefix sums, so each lag
/// costs one pass of products (this runs for every trial of every set).
pub fn best_lag<const D: usize>(a: &[[f64; D]], b: &[[f64; D]], max_lag: usize) -> Option<i64> {
    let n = a.len().min(b.len());
    let max_lag = max_lag.min(n.saturating_sub(2)) as i64;
    // prefix[i][k] = Σ_{t<i} x_t[k], and of the squares.
    let prefix = |x: &[[f64; D]]| {
        let mut sum = vec![[0.0; D]; n + 1];
        let mut sq = vec![[0.0; D]; n + 1];
        for t in 0..n {
            for k in 0..D {
                sum[t + 1][k] = sum[t][k] + x[t][k];
                sq[t + 1][k] = sq[t][k] + x[t][k] * x[t][k];
            }
        }
        (sum, sq)
    };
    let ((sa, qa), (sb, qb)) = (prefix(&a[..n]), prefix(&b[..n]));
    let mut best: Option<(i64, f64)> = None;
    for lag in -max_lag..=max_lag {
        // a[i0 .. i0 + len] against b[j0 .. j0 + len].
        let (i0, j0) = if lag >= 0 {
            (0, lag as usize)
        } else {
            ((-lag) as usize, 0)
        };
        let len = n - lag.unsigned_abs() as usize;
        let l = len as f64;
        let mut products = [0.0; D];
        for (x, y) in a[i0..i0 + len].iter().zip(&b[j0..j0 + len]) {
            for k in 0..D {
                products[k] += x[k] * y[k];
            }
        }
        let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
        for k in 0..D {
            let (suma, sumb) = (sa[i0 + len][k] - sa[i0][k], sb[j0 + len][k] - sb[j0][k]);
            ab += products[k] - suma * sumb / l;
            aa += (qa[i0 + len][k] - qa[i0][k]) - suma * suma / l;
            bb += (qb[j0 + len][k] - qb[j0][k]) - sumb * sumb / l;
        }
        let d = (aa.max(0.0) * bb.max(0.0)).sqrt();
        if d > 1e-300 && d.is_finite() {
            let c = ab / d;
            if best.is_none_or(|(_, b)| c > b) {
                best = Some((lag, c));
            }
        }
    }
    best.map(|(lag, _)| lag)
}

impl TrialSummary {
    /// Summarises a trial. `letters_required` is the writing judge's required run
    /// ([`judge::DEMONSTRATION_LETTERS`] or [`judge::VALIDATION_LETTERS`]); other tasks ignore it.
    pub fn compute(
        samples: &[SampleRecord],
        marks: &[TraceRecord],
        condition: &Condition,
        seed: u64,
        clock: &str,
        letters_required: usize,
    ) -> Result<Self, SummaryError> {
        let first = samples.first().ok_or(SummaryError::NoSamples)?;
        let kin = TouchKinematics::TOUCH;
        let per_joint = |f: &dyn Fn(&SampleRecord, usize) -> f64| {
            [0, 1, 2].map(|j| rms(samples.iter().map(|r| f(r, j))))
        };
        let command_source = if samples
            .iter()
            .any(|r| ControlMode::from_u32(r.mode) == Some(ControlMode::Autonomous))
        {
            CommandSource::Model
        } else {
            CommandSource::Master
        };
        let sync_rms_rad = per_joint(&|r, j| r.theta_command()[j] - r.theta_s()[j]);
        let force_sum_rms_nm = per_joint(&|r, j| r.tau_command()[j] + r.tau_s()[j]);

        let contact: Vec<&SampleRecord> = samples
            .iter()
            .filter(|r| r.f_paper > CONTACT_FORCE_N)
            .collect();
        let joint = |j: usize, f: fn(&SampleRecord) -> [f64; 3]| -> Vec<f64> {
            contact.iter().map(|r| f(r)[j]).collect()
        };
        let force_mirror = ForceMirror {
            contact_cycles: contact.len() as u64,
            residual_ratio: [0, 1, 2].map(|j| {
                let ts = rms(joint(j, SampleRecord::tau_s).into_iter());
                let sum = rms(contact.iter().map(|r| r.tau_command()[j] + r.tau_s()[j]));
                (!contact.is_empty() && ts > 1e-9).then(|| sum / ts)
            }),
            correlation: [0, 1, 2].map(|j| {
                let neg_s: Vec<f64> = joint(j, SampleRecord::tau_s).iter().map(|t| -t).collect();
                correlation(&joint(j, SampleRecord::tau_command), &neg_s)
            }),
        };

        let safe_stop = samples
            .iter()
            .find(|r| ControlMode::from_u32(r.mode) == Some(ControlMode::SafeStop));
        let tip_x = |q: [f64; 3]| kin.forward(&q).x;
        let xs: Vec<f64> = samples.iter().map(|r| tip_x(r.theta_s())).collect();
        let xc: Vec<f64> = samples.iter().map(|r| tip_x(r.theta_command())).collect();
        let command_lead_s = lead_cycles(&xc, &xs, (MAX_LEAD_S / CYCLE_S).round() as usize)
            .map(|l| l as f64 * CYCLE_S);
        let master_lead_s = command_lead_s.filter(|_| command_source == CommandSource::Master);

        let (success, measure) = match *condition {
            Condition::Drawing {
                inclination_deg,
                line,
            } => {
                let ruler = Ruler::new(inclination_deg, line);
                let v = judge::judge_drawing(marks, &ruler);
                let first_mark = marks.first().map(|m| m.cycle);
                let tip_xy = |r: &SampleRecord| {
                    let p = kin.forward(&r.theta_s());
                    Vector2::new(p.x, p.y)
                };
                let over_ruler_before_ink = samples
                    .iter()
                    .take_while(|r| first_mark.is_none_or(|c| r.cycle < c))
                    .any(|r| ruler.covers(tip_xy(r)));
                (
                    v.success,
                    TaskMeasure::Drawing {
                        ink_length_m: v.ink_length_m,
                        line_along_edge_m: v.line_along_edge_m,
                        start_across_edge_m: ruler.into_body(tip_xy(first)),
                        first_mark_s: first_mark
                            .map(|c| c.saturating_sub(first.cycle) as f64 * CYCLE_S),
                        over_ruler_before_ink,
                    },
                )
            }
            Condition::Erasing { .. } => {
                let v = judge::judge_erasing(&xs, first.cycle, marks);
                (
                    v.success,
                    TaskMeasure::Erasing {
                        erased_fraction: v.erased_fraction,
                        reversals: v.reversals.len(),
                        reversals_in_band: v.reversals_in_band,
                        reversals_required: v.reversals_required,
                        kept_running: v.kept_running,
                        reversal_x_m: v.reversals.iter().map(|r| r.x_m).collect(),
                        reversal_time_s: v
                            .reversals
                            .iter()
                            .map(|r| (r.cycle - first.cycle) as f64 * CYCLE_S)
                            .collect(),
                    },
                )
            }
            Condition::Writing { letter, .. } => {
                let v = judge::judge_writing(marks, letter, letters_required);
                (
                    v.success,
                    TaskMeasure::Writing {
                        letter,
                        letters_required,
                        letters_correct_in_a_row: v.longest_correct_run,
                        letters_attempted: v.letters_attempted,
                        letters_correct_anywhere: v.letters_correct_anywhere,
                        strokes_in_order: v.strokes_in_order,
                        stroke_pairs: v.stroke_pairs,
                        first_failure: v.first_failure,
                        ink_inside_outline: judge::writing::ink_inside_outline(marks, letter),
                    },
                )
            }
        };
        Ok(Self {
            task: condition.task(),
            condition: condition.to_string(),
            seed,
            clock: clock.to_string(),
            cycles: samples.len() as u64,
            duration_s: samples.len() as f64 * CYCLE_S,
            command_source,
            sync_rms_rad,
            force_sum_rms_nm,
            force_mirror,
            master_lead_s,
            command_lead_s,
            model: ModelFigures::compute(samples),
            faults: samples.iter().fold(0, |acc, r| acc | r.faults),
            safe_stop_s: safe_stop.map(|r| (r.cycle - first.cycle) as f64 * CYCLE_S),
            safe_stop_reason: safe_stop.map(|r| FaultFlags::from_bits(r.faults).describe()),
            demonstration: DemonstrationStats::compute(samples),
            success,
            measure,
        })
    }

    /// Writes the summary as pretty JSON to `path`.
    pub fn write_json(&self, path: impl AsRef<Path>) -> Result<(), SummaryError> {
        let path = path.as_ref();
        let mut text =
            serde_json::to_string_pretty(self).map_err(|source| SummaryError::Serialise {
                path: path.to_path_buf(),
                source,
            })?;
        text.push('\n');
        std::fs::write(path, text).map_err(|source| SummaryError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}

#[cfg(test)]
pub(crate) mod tests;
