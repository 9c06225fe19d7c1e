//! What a simulated trial is made of: the condition, the seed, the integration sub-steps and
//! the knobs of plant mismatch and operator variation (all with defaults), validated in
//! [`SimConfig::validate`] before anything runs.

use crate::error::SimError;
use serde::{Deserialize, Serialize};
use shared::task::Condition;

/// How much the simulated plant differs from Table I, drawn per seed.
///
/// Why: the controller's DOB and RFOB use Table I; a plant that equals it exactly gives them
/// nothing to do. Real Touch devices have a few per cent of mismatch, Coulomb friction and
/// saturating amplifiers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantVariation {
    /// Relative spread of each inertia, gravity coefficient and D (uniform ±), e.g. 0.03.
    pub mismatch_fraction: f64,
    /// Range of the Coulomb friction level per joint, N·m (uniform).
    pub coulomb_friction_nm: [f64; 2],
    /// Velocity of the tanh regularisation of Coulomb friction, rad/s.
    pub coulomb_smoothing_rad_s: f64,
    /// Range of the unmodelled viscous friction on joints 2 and 3, N·m·s/rad (uniform).
    pub extra_viscous_nms: [f64; 2],
    /// Amplifier saturation per joint, N·m (the hardware clips here, the controller at its own
    /// limit below).
    pub torque_saturation_nm: f64,
    /// Encoder resolution, rad per count.
    pub encoder_resolution_rad: f64,
}

impl Default for PlantVariation {
    fn default() -> Self {
        Self {
            mismatch_fraction: 0.03,
            coulomb_friction_nm: [3.0e-3, 8.0e-3],
            coulomb_smoothing_rad_s: 0.005,
            extra_viscous_nms: [0.2e-3, 0.8e-3],
            torque_saturation_nm: 0.45,
            encoder_resolution_rad: 2.0 * std::f64::consts::PI / 32768.0,
        }
    }
}

/// Whether a simulated person holds the master.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum OperatorMode {
    /// A person demonstrates the task through the master (teleoperation).
    Demonstrating,
    /// Nobody touches the master (autonomous runs, hold-still tests): zero hand force.
    Absent,
}

/// The simulated person: hand impedance, reaction delay and the spread of their trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatorParams {
    /// Whether the operator is there at all.
    pub mode: OperatorMode,
    /// Range of the hand stiffness, N/m (uniform, per trial).
    pub hand_stiffness_n_m: [f64; 2],
    /// Hand damping against the planned velocity, N·s/m (about critical for the master's
    /// apparent mass under 4ch control, ≈ 0.3 kg).
    pub hand_damping_n_s_m: f64,
    /// Range of the human reaction delay of force feedback, s (uniform, per trial).
    pub reaction_delay_s: [f64; 2],
    /// Relative spread of the speed of the whole plan (±).
    pub speed_spread: f64,
    /// Largest start offset in each horizontal axis, m (erasing: where on the line's end the
    /// eraser is put down).
    pub start_offset_m: f64,
    /// Largest offset of the drawing start in each horizontal axis, m: where the hand takes
    /// the stylus up, within a reaching error.
    pub drawing_start_offset_m: f64,
    /// Relative spread of the intended contact force (±).
    pub force_spread: f64,
    /// Range of the tremor frequency (the peak of its spectrum), Hz (uniform, per trial).
    pub tremor_hz: [f64; 2],
    /// Width of the tremor's spectral peak (half power), Hz.
    pub tremor_bandwidth_hz: f64,
    /// Range of the tremor's RMS displacement of the hand per axis, m (uniform, per trial).
    pub tremor_rms_m: [f64; 2],
    /// Range of the force-regulation noise: the pressing force's coefficient of variation
    /// (uniform, per trial).
    pub force_noise_cv: [f64; 2],
    /// Largest direction error of a planned straight motion in erasing and of a letter's
    /// rotation in writing, degrees (±).
    pub direction_error_deg: f64,
    /// Largest error of the direction a person means to draw along the ruler, degrees (±).
    pub stroke_direction_error_deg: f64,
    /// Largest offset of a written letter in each horizontal axis, m (the outline is ±4 mm).
    pub letter_offset_m: f64,
    /// Standard deviation of the slow random hand force, N.
    pub drift_force_n: f64,
}

impl Default for OperatorParams {
    fn default() -> Self {
        Self {
            mode: OperatorMode::Demonstrating,
            hand_stiffness_n_m: [250.0, 350.0],
            hand_damping_n_s_m: 18.0,
            reaction_delay_s: [0.10, 0.15],
            speed_spread: 0.15,
            start_offset_m: 0.003,
            drawing_start_offset_m: 0.006,
            force_spread: 0.25,
            tremor_hz: [8.0, 12.0],
            tremor_bandwidth_hz: 3.0,
            tremor_rms_m: [25e-6, 60e-6],
            force_noise_cv: [0.03, 0.08],
            direction_error_deg: 2.0,
            stroke_direction_error_deg: 6.0,
            letter_offset_m: 0.001,
            drift_force_n: 0.04,
        }
    }
}

/// Everything one simulated trial needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Task and environment.
    pub condition: Condition,
    /// Seed of every random draw (plant, operator); same seed, same trial, bit for bit.
    pub seed: u64,
    /// Integration sub-steps per 1 ms control period (10 ⇒ 0.1 ms, stiff enough for contact).
    pub substeps: u32,
    /// Trial length, s; `None` takes the task's demonstration length. Sizes the mark buffer
    /// and sets [`SensorSample::FLAG_LAST`](shared::msg::SensorSample::FLAG_LAST).
    pub duration_s: Option<f64>,
    /// Plant mismatch knobs.
    pub plant: PlantVariation,
    /// Operator knobs.
    pub operator: OperatorParams,
}

impl SimConfig {
    /// A demonstration trial of `condition` with default knobs.
    pub fn new(condition: Condition, seed: u64) -> Self {
        Self {
            condition,
            seed,
            substeps: 10,
            duration_s: None,
            plant: PlantVariation::default(),
            operator: OperatorParams::default(),
        }
    }

    /// The same trial with nobody at the master.
    pub fn without_operator(mut self) -> Self {
        self.operator.mode = OperatorMode::Absent;
        self
    }

    /// Trial length in seconds.
    pub fn duration(&self) -> f64 {
        self.duration_s
            .unwrap_or_else(|| self.condition.task().demonstration_duration_s())
    }

    /// Checks every knob; a config that passes cannot make [`Simulator::new`](crate::Simulator::new) fail
    /// except through an unreachable start.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad =
            |what: &'static str, why: &'static str| Err(SimError::InvalidConfig { what, why });
        if self.substeps == 0 || self.substeps > 1000 {
            return bad("substeps", "must be 1..=1000");
        }
        let d = self.duration();
        if !(d.is_finite() && d > 0.0 && d <= 3600.0) {
            return bad(
                "duration_s",
                "must be finite, positive and at most one hour",
            );
        }
        let p = &self.plant;
        let range_ok =
            |r: [f64; 2]| r[0].is_finite() && r[1].is_finite() && 0.0 <= r[0] && r[0] <= r[1];
        if !(p.mismatch_fraction.is_finite() && (0.0..0.5).contains(&p.mismatch_fraction)) {
            return bad("plant.mismatch_fraction", "must lie in 0..0.5");
        }
        if !range_ok(p.coulomb_friction_nm) || !range_ok(p.extra_viscous_nms) {
            return bad(
                "plant friction ranges",
                "must be finite, non-negative, low <= high",
            );
        }
        if !(p.coulomb_smoothing_rad_s.is_finite() && p.coulomb_smoothing_rad_s > 0.0) {
            return bad("plant.coulomb_smoothing_rad_s", "must be positive");
        }
        if !(p.torque_saturation_nm.is_finite() && p.torque_saturation_nm > 0.0) {
            return bad("plant.torque_saturation_nm", "must be positive");
        }
        if !(p.encoder_resolution_rad.is_finite() && p.encoder_resolution_rad >= 0.0) {
            return bad("plant.encoder_resolution_rad", "must be non-negative");
        }
        let o = &self.operator;
        if !range_ok(o.hand_stiffness_n_m) || o.hand_stiffness_n_m[0] <= 0.0 {
            return bad(
                "operator.hand_stiffness_n_m",
                "must be positive, low <= high",
            );
        }
        if !range_ok(o.reaction_delay_s) || o.reaction_delay_s[1] > 1.0 {
            return bad(
                "operator.reaction_delay_s",
                "must lie in 0..1 s, low <= high",
            );
        }
        if !range_ok(o.tremor_hz) {
            return bad("operator.tremor_hz", "must be non-negative, low <= high");
        }
        if !range_ok(o.tremor_rms_m) || o.tremor_rms_m[1] > 0.002 {
            return bad(
                "operator.tremor_rms_m",
                "must lie in 0..0.002 m, low <= high",
            );
        }
        if !range_ok(o.force_noise_cv) || o.force_noise_cv[1] > 0.5 {
            return bad("operator.force_noise_cv", "must lie in 0..0.5, low <= high");
        }
        for (what, v, hi) in [
            ("operator.hand_damping_n_s_m", o.hand_damping_n_s_m, 1e3),
            ("operator.speed_spread", o.speed_spread, 0.5),
            ("operator.start_offset_m", o.start_offset_m, 0.02),
            (
                "operator.drawing_start_offset_m",
                o.drawing_start_offset_m,
                0.02,
            ),
            ("operator.force_spread", o.force_spread, 0.5),
            ("operator.tremor_bandwidth_hz", o.tremor_bandwidth_hz, 20.0),
            ("operator.direction_error_deg", o.direction_error_deg, 20.0),
            (
                "operator.stroke_direction_error_deg",
                o.stroke_direction_error_deg,
                20.0,
            ),
            ("operator.letter_offset_m", o.letter_offset_m, 0.004),
            ("operator.drift_force_n", o.drift_force_n, 2.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(SimError::InvalidConfig {
                    what,
                    why: "out of its range (non-negative, finite, not absurd)",
                });
            }
        }
        Ok(())
    }
}
