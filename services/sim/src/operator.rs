//! The person at the master: a hand impedance pulling the master's tip along the plan, with an
//! intended contact force that is realised by aiming slightly into the surface and regulated by
//! what the hand feels, a reaction delay, friction compensation, physiological tremor (a
//! narrow-band random motion of the hand), force-regulation noise and slow drift. Every
//! parameter, its source and its measured effect: docs/results/demonstrations.md.
//!
//! Why this shape: under 4ch bilateral control the hand's own force equals the slave's contact
//! force (action = reaction), so "what the hand feels" is the hand's force. A person regulates
//! it with a delay of 100–150 ms and, against friction they know, pushes ahead of the motion:
//! that is the master leading the slave which S2M/SM2SM models can learn and S2S cannot.

use crate::config::{OperatorMode, OperatorParams};
use crate::plan::{Plan, PlanSample};
use crate::world::Environment;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use shared::params::CONTROL_PERIOD_S;
use shared::task::geometry::ERASING_REVERSAL_X_M;
use shared::task::Task;

/// Largest hand force a person applies to a Touch stylus, N (a clamp, rarely reached).
const MAX_HAND_FORCE_N: f64 = 8.0;
/// Time constant of pressing onto a surface, s.
const PRESS_TIME_CONSTANT_S: f64 = 0.12;
/// Time constant of letting go of a surface, s (a person stops pressing faster than they
/// build up a force: lifting a pen is quick).
const RELEASE_TIME_CONSTANT_S: f64 = 0.03;
/// Crossover of the force-regulation loop, rad/s (well below 1/(4·delay) for stability).
const FORCE_LOOP_CROSSOVER_RAD_S: f64 = 2.0;
/// Range of the depth correction the force loop may add, m.
const DEPTH_CORRECTION_RANGE_M: [f64; 2] = [-0.004, 0.008];
/// Planned speed at which friction compensation reaches its full value, m/s.
const FRICTION_COMPENSATION_SPEED_M_S: f64 = 0.02;
/// Gain of the visual correction while writing, 1/s (slow: the loop has the human delay and
/// the bilateral lag in it).
const VISUAL_GAIN_PER_S: f64 = 2.5;
/// Largest visual correction, m.
const VISUAL_CORRECTION_MAX_M: f64 = 0.004;
/// How far ahead of the plan a practised writer moves the hand, s: they know the pen trails
/// the hand under bilateral control and lead it by about that lag (writing only).
const WRITING_LEAD_S: f64 = 0.05;
/// How far the pen swings out per unit of planned acceleration, s² (writing only; found by
/// writing with this device, as a person learns it: bowls of B came out wide and stroke ends
/// overshot by about this times the acceleration).
const WRITING_SWING_S2: f64 = 0.0032;
/// Time constant with which the visual correction fades while the pen is up, s.
const VISUAL_FORGET_S: f64 = 0.1;
/// Time bins of what a writer remembers of the last letter, s.
const LETTER_MEMORY_BIN_S: f64 = 0.01;
/// Bins per pen-down segment of a letter (longer segments share the last one).
const LETTER_MEMORY_BINS: usize = 250;
/// Fraction of the last letter's cross-track miss a writer corrects at the same moment of
/// the next letter (they see where the bowl came out low or wide and aim that much the other
/// way next time).
const LETTER_LEARNING: f64 = 0.4;
/// Largest such remembered correction, m.
const LETTER_CORRECTION_MAX_M: f64 = 0.003;
/// Time constant with which the hand blends the remembered corrections, s.
const LETTER_CORRECTION_TIME_S: f64 = 0.02;
/// Correlation time of the slow random hand force, s.
const DRIFT_TIME_S: f64 = 0.3;
/// Correlation time of the force-regulation noise, s: isometric force fluctuations carry most
/// of their power below 2–3 Hz (Slifkin & Newell 1999, J. Exp. Psychol. Hum. Percept.
/// Perform. 25:837), which an Ornstein–Uhlenbeck process with a 1.6 Hz corner stands for.
const FORCE_NOISE_TIME_S: f64 = 0.1;
/// Fraction of the intended ruler force that, felt, tells the person the pencil is at the
/// ruler (from then on they regulate the force there).
const RULER_FELT_FRACTION: f64 = 0.3;

/// What the person perceives in one cycle (and acts on a reaction delay later).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Percept {
    /// Felt force pressing onto the paper, N.
    paper_n: f64,
    /// Felt force pressing into the ruler, N.
    ruler_n: f64,
    /// Where the slave's tool was seen, m.
    seen_m: Vector3<f64>,
    /// Where the plan had it then, m.
    planned_m: Vector3<f64>,
    /// The plan's velocity then, m/s.
    planned_velocity_m_s: Vector3<f64>,
    /// The pen was down (pressing and felt).
    pen_down: bool,
    /// Where in the letter the plan was (see [`Operator::memory_index`]).
    slot: Option<usize>,
}

impl Percept {
    fn at(p: &Vector3<f64>) -> Self {
        Self {
            paper_n: 0.0,
            ruler_n: 0.0,
            seen_m: *p,
            planned_m: *p,
            planned_velocity_m_s: Vector3::zeros(),
            pen_down: false,
            slot: None,
        }
    }
}

/// One person, for one trial (all spreads drawn in `new`).
#[derive(Debug, Clone)]
pub struct Operator {
    mode: OperatorMode,
    plan: Plan,
    hint: usize,
    stiffness_n_m: f64,
    damping_n_s_m: f64,
    intended_paper_n: f64,
    intended_ruler_n: f64,
    friction_compensation_n: f64,
    tremor: Tremor,
    tremor_m: Vector3<f64>,
    force_noise_cv: f64,
    force_noise: f64,
    drift_sigma_n: f64,
    drift_n: Vector3<f64>,
    rng: ChaCha8Rng,
    ruler_normal: Vector3<f64>,
    press_paper: f64,
    press_ruler: f64,
    paper_press_time_s: f64,
    ruler_press_time_s: f64,
    correction_paper_m: f64,
    correction_ruler_m: f64,
    /// Ring of what the person perceived, one entry per cycle, read one delay later.
    felt: Vec<Percept>,
    felt_head: usize,
    seen_m: Vector3<f64>,
    visual_correction_m: Vector3<f64>,
    visual_servo: bool,
    delay_s: f64,
    sample: PlanSample,
    lead_hint: usize,
    lead_hints: [usize; 2],
    lead_s: f64,
    amplitude: AmplitudeAdaptation,
    target_m: Vector3<f64>,
    target_velocity_m_s: Vector3<f64>,
    feedforward_n: Vector3<f64>,
    /// Where the pen missed the plan in the letters written so far, per moment of a letter,
    /// as the correction the hand now makes there, m (writing only).
    letter_memory: Vec<Vector3<f64>>,
    letter_correction_m: Vector3<f64>,
    /// The ruler has been felt this trial (its force is regulated from then on).
    ruler_felt: bool,
    t_s: f64,
}

impl Operator {
    /// A person following `plan` in `env`'s task, drawn from `rng`.
    pub fn new(
        params: &OperatorParams,
        plan: Plan,
        env: &Environment,
        task: Task,
        force_factor: f64,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let pick = |rng: &mut ChaCha8Rng, r: [f64; 2]| {
            if r[1] > r[0] {
                rng.gen_range(r[0]..=r[1])
            } else {
                r[0]
            }
        };
        let stiffness_n_m = pick(rng, params.hand_stiffness_n_m);
        let delay_s = pick(rng, params.reaction_delay_s);
        let delay_cycles = (delay_s / CONTROL_PERIOD_S).round() as usize;
        let (paper_n, ruler_n) = match task {
            Task::Drawing => (0.8, 0.6),
            Task::Erasing => (1.5, 0.0),
            Task::Writing => (0.6, 0.0),
        };
        let mu = env.tool.paper_friction;
        let compensation = rng.gen_range(0.4..=0.8);
        let tremor = Tremor::new(
            pick(rng, params.tremor_hz),
            params.tremor_bandwidth_hz,
            pick(rng, params.tremor_rms_m),
        );
        let force_noise_cv = pick(rng, params.force_noise_cv);
        let sample = plan.sample(0.0, &mut 0);
        let plan_letter_segments = plan.letter_segments();
        Self {
            mode: params.mode,
            ruler_normal: plan.ruler_normal.unwrap_or_else(Vector3::zeros),
            plan,
            hint: 0,
            stiffness_n_m,
            damping_n_s_m: params.hand_damping_n_s_m,
            intended_paper_n: paper_n * force_factor,
            intended_ruler_n: ruler_n * force_factor,
            friction_compensation_n: compensation * mu * paper_n * force_factor,
            tremor,
            tremor_m: Vector3::zeros(),
            force_noise_cv,
            force_noise: 0.0,
            drift_sigma_n: params.drift_force_n,
            drift_n: Vector3::zeros(),
            rng: ChaCha8Rng::seed_from_u64(rng.gen()),
            press_paper: 0.0,
            press_ruler: 0.0,
            paper_press_time_s: 0.0,
            ruler_press_time_s: 0.0,
            correction_paper_m: 0.0,
            correction_ruler_m: 0.0,
            felt: vec![Percept::at(&sample.position_m); delay_cycles + 1],
            felt_head: 0,
            seen_m: sample.position_m,
            visual_correction_m: Vector3::zeros(),
            visual_servo: task == Task::Writing,
            delay_s,
            lead_hint: 0,
            lead_hints: [0; 2],
            lead_s: if task == Task::Writing {
                WRITING_LEAD_S
            } else {
                0.0
            },
            amplitude: AmplitudeAdaptation::new(task == Task::Erasing),
            target_m: sample.position_m,
            target_velocity_m_s: Vector3::zeros(),
            feedforward_n: Vector3::zeros(),
            letter_memory: match (task, plan_letter_segments) {
                (Task::Writing, Some(n)) => vec![Vector3::zeros(); n * LETTER_MEMORY_BINS],
                _ => Vec::new(),
            },
            letter_correction_m: Vector3::zeros(),
            ruler_felt: false,
            t_s: 0.0,
            sample,
        }
    }

    /// The plan this person follows.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The plan's sample of the current cycle.
    pub fn plan_sample(&self) -> &PlanSample {
        &self.sample
    }

    /// Where the hand aims the master's tip this cycle, m (plan, lead, corrections, depth).
    pub fn target_m(&self) -> Vector3<f64> {
        self.target_m
    }

    /// The drawn reaction delay, s.
    pub fn delay_s(&self) -> f64 {
        self.delay_s
    }

    /// The drawn hand stiffness, N/m.
    pub fn stiffness_n_m(&self) -> f64 {
        self.stiffness_n_m
    }

    /// Which moment of the letter `sample` (the plan at `t_s`) is, as an index into the
    /// letter memory: pen-down segments only.
    fn memory_index(&self, sample: &PlanSample, t_s: f64) -> Option<usize> {
        if self.letter_memory.is_empty() || !sample.press_paper {
            return None;
        }
        let segment = sample.segment as usize;
        let slot = self.plan.letter_slot(segment)?;
        let seg = self.plan.segments().get(segment)?;
        let bin = (((t_s - seg.start_s) / LETTER_MEMORY_BIN_S).max(0.0) as usize)
            .min(LETTER_MEMORY_BINS - 1);
        Some(slot * LETTER_MEMORY_BINS + bin)
    }

    /// Updates what the person aims at for the period starting at `t_s` (once per cycle).
    /// `slave_tip_m` is where the slave's tool is now (the person sees it, a delay later).
    pub fn begin_cycle(&mut self, t_s: f64, slave_tip_m: &Vector3<f64>) {
        let dt = CONTROL_PERIOD_S;
        self.t_s = t_s;
        self.sample = self.plan.sample(t_s, &mut self.hint);
        let s = self.sample;
        let rate = |on: bool| {
            dt / if on {
                PRESS_TIME_CONSTANT_S
            } else {
                RELEASE_TIME_CONSTANT_S
            }
        };
        self.press_paper +=
            rate(s.press_paper) * (f64::from(u8::from(s.press_paper)) - self.press_paper);
        self.press_ruler +=
            rate(s.press_ruler) * (f64::from(u8::from(s.press_ruler)) - self.press_ruler);
        self.paper_press_time_s = if s.press_paper {
            self.paper_press_time_s + dt
        } else {
            0.0
        };
        self.ruler_press_time_s = if s.press_ruler {
            self.ruler_press_time_s + dt
        } else {
            0.0
        };

        // What the hand felt one reaction delay ago (the oldest entry of the ring).
        let felt = self.felt[self.felt_head];
        let ki = FORCE_LOOP_CROSSOVER_RAD_S / self.stiffness_n_m;
        let [lo, hi] = DEPTH_CORRECTION_RANGE_M;
        // Force regulation noise: what the person means to press with wanders by a few per
        // cent, slowly (signal-dependent motor noise), on the paper and on the ruler alike.
        let decay = dt / FORCE_NOISE_TIME_S;
        let n: f64 = StandardNormal.sample(&mut self.rng);
        self.force_noise += -decay * self.force_noise + (2.0 * decay).sqrt() * n;
        let wobble = 1.0 + self.force_noise_cv * self.force_noise;
        let (paper_n, ruler_n) = (
            self.intended_paper_n * wobble,
            self.intended_ruler_n * wobble,
        );
        if self.paper_press_time_s > self.delay_s + 0.1 {
            self.correction_paper_m =
                (self.correction_paper_m + ki * (paper_n - felt.paper_n) * dt).clamp(lo, hi);
        }
        // The ruler force is regulated only once the ruler is felt: before the pencil meets
        // it, pressing "into the ruler" is just aiming at the edge.
        if self.ruler_press_time_s > self.delay_s + 0.1
            && (self.ruler_felt || felt.ruler_n > RULER_FELT_FRACTION * ruler_n)
        {
            self.ruler_felt = true;
            self.correction_ruler_m =
                (self.correction_ruler_m + ki * (ruler_n - felt.ruler_n) * dt).clamp(lo, hi);
        }
        let paper_depth =
            self.press_paper * (paper_n / self.stiffness_n_m + self.correction_paper_m);
        let ruler_depth =
            self.press_ruler * (ruler_n / self.stiffness_n_m + self.correction_ruler_m);
        self.amplitude.observe(felt.seen_m.x);
        if self.visual_servo && !s.press_paper {
            // Between strokes the writer aims afresh at the next stroke's start: what they
            // corrected along the last one fades.
            self.visual_correction_m *= 1.0 - dt / VISUAL_FORGET_S;
        }
        if self.visual_servo && felt.pen_down {
            // Watching the pen: pull the hand's aim towards where the ink should be, across
            // the stroke and along it (the lead already takes up the usual lag, so what is
            // left along the stroke is the pen sticking or running ahead, which the writer
            // sees as a stroke coming out short or long).
            let mut miss = felt.planned_m - felt.seen_m;
            miss.z = 0.0;
            self.visual_correction_m += miss * (VISUAL_GAIN_PER_S * dt);
            let n = self.visual_correction_m.norm();
            if n > VISUAL_CORRECTION_MAX_M {
                self.visual_correction_m *= VISUAL_CORRECTION_MAX_M / n;
            }
            if let Some(i) = felt.slot {
                // What is remembered is the shape (the ink running wide or low), not the
                // timing: the miss along the motion is the usual lag, left out.
                let v = felt.planned_velocity_m_s;
                let speed = v.norm();
                let mut shape = miss;
                if speed > 0.005 {
                    let along = v / speed;
                    shape -= along * shape.dot(&along);
                }
                let m = &mut self.letter_memory[i];
                *m += shape * (LETTER_LEARNING * dt / LETTER_MEMORY_BIN_S);
                let n = m.norm();
                if n > LETTER_CORRECTION_MAX_M {
                    *m *= LETTER_CORRECTION_MAX_M / n;
                }
            }
        }
        // What went wrong here in the last letter, the hand now puts right in advance.
        let remembered = self
            .memory_index(&s, t_s)
            .map_or(Vector3::zeros(), |i| self.letter_memory[i]);
        self.letter_correction_m +=
            (remembered - self.letter_correction_m) * (dt / LETTER_CORRECTION_TIME_S);
        // The hand aims where the plan will be one lag ahead (the pen then follows the plan).
        let aim = if self.lead_s > 0.0 {
            self.plan.sample(t_s + self.lead_s, &mut self.lead_hint)
        } else {
            s
        };
        let mut planned = aim.position_m + self.visual_correction_m + self.letter_correction_m;
        if self.lead_s > 0.0 {
            // The pen swings out by about its acceleration times WRITING_SWING_S2 (the
            // slave's inertia on the soft bilateral coupling: outward in curves, past the end
            // of a stroke): a practised writer aims that much against the planned acceleration.
            const H: f64 = 0.02;
            let before = self
                .plan
                .sample(t_s + self.lead_s - H, &mut self.lead_hints[0]);
            let after = self
                .plan
                .sample(t_s + self.lead_s + H, &mut self.lead_hints[1]);
            let accel = (after.position_m + before.position_m - aim.position_m * 2.0) / (H * H);
            planned += accel * WRITING_SWING_S2;
        }
        planned.x = self.amplitude.widen(planned.x);
        // Physiological tremor moves the hand itself (its equilibrium), in every direction.
        self.tremor_m = self.tremor.step(&mut self.rng);
        self.target_m =
            planned - Vector3::z() * paper_depth + self.ruler_normal * ruler_depth + self.tremor_m;
        self.seen_m = *slave_tip_m;
        self.target_velocity_m_s = aim.velocity_m_s;

        // Friction compensation: push ahead along the planned motion while pressing.
        let v = aim.velocity_m_s;
        let speed = v.norm();
        let ahead = v
            / (speed * speed + FRICTION_COMPENSATION_SPEED_M_S * FRICTION_COMPENSATION_SPEED_M_S)
                .sqrt();
        let ff = ahead * (self.friction_compensation_n * self.press_paper);
        // A slow Ornstein–Uhlenbeck drift of the hand force (posture, not tremor).
        let decay = dt / DRIFT_TIME_S;
        let kick = self.drift_sigma_n * (2.0 * decay).sqrt();
        for axis in 0..3 {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            self.drift_n[axis] += -decay * self.drift_n[axis] + kick * n;
        }
        self.feedforward_n = ff + self.drift_n;
    }

    /// The hand's force on the master tip at `tip_m` moving at `velocity_m_s`, N (world frame).
    #[inline]
    pub fn hand_force(&self, tip_m: &Vector3<f64>, velocity_m_s: &Vector3<f64>) -> Vector3<f64> {
        if self.mode == OperatorMode::Absent {
            return Vector3::zeros();
        }
        let f = (self.target_m - tip_m) * self.stiffness_n_m
            + (self.target_velocity_m_s - velocity_m_s) * self.damping_n_s_m
            + self.feedforward_n;
        let n = f.norm();
        if n > MAX_HAND_FORCE_N {
            f * (MAX_HAND_FORCE_N / n)
        } else {
            f
        }
    }

    /// Records what the hand felt over the period that just ended (its mean force).
    pub fn end_cycle(&mut self, mean_hand_force_n: &Vector3<f64>) {
        let paper = -mean_hand_force_n.z;
        let ruler = mean_hand_force_n.dot(&self.ruler_normal);
        let slot = self.memory_index(&self.sample, self.t_s);
        self.felt[self.felt_head] = Percept {
            slot,
            paper_n: paper,
            ruler_n: ruler,
            seen_m: self.seen_m,
            planned_m: self.sample.position_m,
            planned_velocity_m_s: self.sample.velocity_m_s,
            pen_down: self.sample.press_paper && paper > 0.5 * self.intended_paper_n,
        };
        self.felt_head = (self.felt_head + 1) % self.felt.len();
    }
}

/// Physiological tremor: a narrow-band random displacement of the hand, per axis, from white
/// noise through a resonance at the person's tremor frequency (an AR(2) process stepped once
/// per control period). Physiological tremor is a random oscillation with a spectral peak at
/// 8–12 Hz a few Hz wide, not a sinusoid (McAuley & Marsden 2000, Brain 123:1545; Elble 1996).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tremor {
    a1: f64,
    a2: f64,
    gain_m: f64,
    last: [Vector3<f64>; 2],
}

impl Tremor {
    /// A tremor at `hz` with a peak `bandwidth_hz` wide (half power) and `rms_m` per axis.
    fn new(hz: f64, bandwidth_hz: f64, rms_m: f64) -> Self {
        let dt = CONTROL_PERIOD_S;
        let w0 = std::f64::consts::TAU * hz.max(0.1);
        let zeta = (bandwidth_hz / (2.0 * hz.max(0.1))).clamp(0.01, 0.9);
        let r = (-zeta * w0 * dt).exp();
        let wd = w0 * (1.0 - zeta * zeta).sqrt();
        let (a1, a2) = (2.0 * r * (wd * dt).cos(), -r * r);
        // Stationary variance of y = a1·y₋₁ + a2·y₋₂ + e with unit-variance e.
        let variance = (1.0 - a2) / ((1.0 + a2) * ((1.0 - a2).powi(2) - a1 * a1));
        Self {
            a1,
            a2,
            gain_m: rms_m / variance.sqrt(),
            last: [Vector3::zeros(); 2],
        }
    }

    /// The hand's tremor displacement this period, m.
    fn step(&mut self, rng: &mut ChaCha8Rng) -> Vector3<f64> {
        let e = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
        let y = self.last[0] * self.a1 + self.last[1] * self.a2 + e;
        self.last = [y, self.last[0]];
        y * self.gain_m
    }
}

/// Gain of the per-reversal amplitude correction (fraction of the miss corrected next time).
const AMPLITUDE_LEARNING: f64 = 0.4;
/// Extra amplitude a practised person starts with (they know the eraser falls short).
const AMPLITUDE_GAIN_PRIOR: f64 = 0.25;
/// Largest extra amplitude a person adds, as a fraction of the plan.
const AMPLITUDE_GAIN_MAX: f64 = 0.6;
/// Time constant with which a new amplitude is taken up, s.
const AMPLITUDE_TIME_CONSTANT_S: f64 = 0.3;

/// Erasing: the person watches where the eraser turns and, if it turned short of where they
/// meant (friction and the bilateral lag eat the stroke), sweeps the master wider next time.
/// This is the compensation the paper says S2S models lose: the master's motion is larger
/// and earlier than the slave's.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AmplitudeAdaptation {
    enabled: bool,
    /// Extremes of the seen x since the last reversal, and the direction of travel.
    high_m: f64,
    low_m: f64,
    rising: Option<bool>,
    target_gain: f64,
    gain: f64,
    /// Where the plan holds the eraser before the first stroke (x, m), once seen.
    rest_x_m: Option<f64>,
    /// How much of the gain the person applies yet: 0 while holding the eraser at rest at
    /// the start, rising to 1 as the first stroke reaches the middle of the line.
    engaged: f64,
}

impl AmplitudeAdaptation {
    fn new(enabled: bool) -> Self {
        Self {
            enabled,
            high_m: f64::NEG_INFINITY,
            low_m: f64::INFINITY,
            rising: None,
            target_gain: if enabled { AMPLITUDE_GAIN_PRIOR } else { 0.0 },
            gain: if enabled { AMPLITUDE_GAIN_PRIOR } else { 0.0 },
            rest_x_m: None,
            engaged: 0.0,
        }
    }

    /// The planned x swept wider by the gain, about the middle of the line (x = 0). The
    /// eraser held at rest before the first stroke stays where it is: a person who sweeps
    /// wider does so while sweeping (scaling the rest position too dragged the eraser 7–10 mm
    /// aside in the first 0.1 s). The gain comes in over the first half-stroke, so the target
    /// stays continuous.
    fn widen(&mut self, x_m: f64) -> f64 {
        if !self.enabled {
            return x_m;
        }
        let rest = *self.rest_x_m.get_or_insert(x_m);
        if self.engaged < 1.0 {
            self.engaged = if rest < 0.0 {
                self.engaged.max(((x_m - rest) / -rest).clamp(0.0, 1.0))
            } else {
                1.0
            };
        }
        x_m * (1.0 + self.gain * self.engaged)
    }

    /// One cycle of the seen slave x.
    fn observe(&mut self, x_m: f64) {
        if !self.enabled {
            return;
        }
        const HYSTERESIS_M: f64 = 0.004;
        self.high_m = self.high_m.max(x_m);
        self.low_m = self.low_m.min(x_m);
        let reversal = match self.rising {
            None => {
                if x_m - self.low_m > HYSTERESIS_M {
                    self.rising = Some(true);
                }
                None
            }
            Some(true) if self.high_m - x_m > HYSTERESIS_M => Some(self.high_m),
            Some(false) if x_m - self.low_m > HYSTERESIS_M => Some(-self.low_m),
            Some(_) => None,
        };
        if let Some(reach) = reversal {
            let miss = (ERASING_REVERSAL_X_M - reach) / ERASING_REVERSAL_X_M;
            self.target_gain =
                (self.target_gain + AMPLITUDE_LEARNING * miss).clamp(0.0, AMPLITUDE_GAIN_MAX);
            self.rising = self.rising.map(|r| !r);
            self.high_m = x_m;
            self.low_m = x_m;
        }
        self.gain += CONTROL_PERIOD_S / AMPLITUDE_TIME_CONSTANT_S * (self.target_gain - self.gain);
    }
}
