//! Table I of the paper: identified plant parameters and controller gains.
//!
//! Raw values are SI (the paper states them in milli-units: mkg·m², mN·m). They are kept in a
//! `Copy` struct so every process and test builds the same controller from one place.

use serde::{Deserialize, Serialize};

/// Number of joints of a Touch-like device.
pub const JOINTS: usize = 3;

/// A value per joint (joint 1 = base yaw, joint 2 = shoulder, joint 3 = elbow, absolute).
pub type JointVec = [f64; JOINTS];

/// Control period of the 1 kHz loop, seconds.
pub const CONTROL_PERIOD_S: f64 = 1e-3;
/// Control period of the 1 kHz loop, nanoseconds.
pub const CONTROL_PERIOD_NS: u64 = 1_000_000;
/// Period of the model's steps in autonomous operation (the paper's 20 ms), control cycles.
pub const MODEL_PERIOD_CYCLES: u64 = 20;
/// Period of the model's steps, seconds.
pub const MODEL_STEP_PERIOD_S: f64 = MODEL_PERIOD_CYCLES as f64 * CONTROL_PERIOD_S;
/// A force command (a model's τ for the slave's force channel) beyond this multiple of the
/// motor limit is one the robot cannot follow: a model whose trained range reaches beyond it
/// is refused before a run, and a command beyond it latches safe stop.
pub const MAX_FORCE_COMMAND_RATIO: f64 = 1.5;

/// Identified plant model of one Touch device (Table I). Used by the controller's DOB/RFOB and,
/// perturbed, by the simulated plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantParams {
    /// Joint inertia J1..J3, kg·m².
    pub inertia_kgm2: JointVec,
    /// Gravity coefficients G1, G2, G3, N·m (G1 cos θ2 + G2 sin θ3 on joint 2, G3 sin θ3 on 3).
    pub gravity_nm: JointVec,
    /// Viscous friction coefficient D of joint 1, N·m·s/rad (kg·m²/s).
    pub viscous_friction_nms: f64,
}

impl PlantParams {
    /// The paper's identified values.
    pub const TABLE_I: Self = Self {
        inertia_kgm2: [2.55e-3, 4.30e-3, 1.12e-3],
        gravity_nm: [79.0e-3, 55.0e-3, 33.0e-3],
        viscous_friction_nms: 4.55e-3,
    };

    /// Gravity torque the plant model predicts at `theta`, N·m.
    pub fn gravity_torque(&self, theta: &JointVec) -> JointVec {
        let [g1, g2, g3] = self.gravity_nm;
        [
            0.0,
            g1 * theta[1].cos() + g2 * theta[2].sin(),
            g3 * theta[2].sin(),
        ]
    }

    /// Friction + gravity the RFOB removes from the DOB estimate (PAPER-NOTES, τres equations).
    pub fn modelled_load(&self, theta: &JointVec, dtheta: &JointVec) -> JointVec {
        let g = self.gravity_torque(theta);
        [self.viscous_friction_nms * dtheta[0], g[1], g[2]]
    }
}

/// 4ch bilateral gains and observer cut-offs (Table I).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControlGains {
    /// Position gain Kp, 1/s².
    pub kp: f64,
    /// Velocity gain Kd, 1/s.
    pub kd: f64,
    /// Force gain Kf, dimensionless.
    pub kf: f64,
    /// Pseudo-differentiation cut-off g, rad/s.
    pub pseudo_diff_cutoff_rad_s: f64,
    /// DOB cut-off gDOB, rad/s.
    pub dob_cutoff_rad_s: f64,
    /// RFOB cut-off gRFOB, rad/s.
    pub rfob_cutoff_rad_s: f64,
}

impl ControlGains {
    /// The paper's gains.
    pub const TABLE_I: Self = Self {
        kp: 121.0,
        kd: 22.0,
        kf: 1.0,
        pseudo_diff_cutoff_rad_s: 40.0,
        dob_cutoff_rad_s: 40.0,
        rfob_cutoff_rad_s: 40.0,
    };
}

/// Safety limits enforced by the controller (not in the paper; chosen for a Touch-class device).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafetyLimits {
    /// Largest motor torque the controller commands per joint, N·m.
    pub max_torque_nm: JointVec,
    /// Soft joint limits (lower), rad. Beyond them a stiff virtual wall pushes back.
    pub joint_min_rad: JointVec,
    /// Soft joint limits (upper), rad.
    pub joint_max_rad: JointVec,
    /// Virtual-wall stiffness beyond a soft limit, N·m/rad.
    pub limit_stiffness_nm_rad: f64,
    /// Virtual-wall damping beyond a soft limit, N·m·s/rad.
    pub limit_damping_nms_rad: f64,
    /// Consecutive missing sensor samples tolerated before a safe stop (realtime mode).
    /// 6: a hardware silent for ≈ 5 ms is tolerated, as 5 did before the hardware's phase
    /// lead — reading 0.2 ms before the tick instead of right after the last command, a stall
    /// that begins in the hardware's sleep costs one tick more.
    pub max_stale_cycles: u32,
}

impl SafetyLimits {
    /// Defaults sized for a Touch device (peak ≈ 3.3 N at ≈ 0.135 m ⇒ ≈ 0.45 N·m).
    pub const DEFAULT: Self = Self {
        max_torque_nm: [0.40, 0.40, 0.40],
        joint_min_rad: [-1.0, -0.35, -0.85],
        joint_max_rad: [1.0, 1.75, 1.25],
        limit_stiffness_nm_rad: 2.0,
        limit_damping_nms_rad: 0.02,
        max_stale_cycles: 6,
    };
}

impl Default for PlantParams {
    fn default() -> Self {
        Self::TABLE_I
    }
}
impl Default for ControlGains {
    fn default() -> Self {
        Self::TABLE_I
    }
}
impl Default for SafetyLimits {
    fn default() -> Self {
        Self::DEFAULT
    }
}
