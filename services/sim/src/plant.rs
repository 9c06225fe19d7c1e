//! One Touch-like 3-DOF arm as the simulator integrates it, per joint:
//! Jᵢ·θ̈ᵢ = τmotor,i − gravityᵢ(θ) − Dᵢ·θ̇ᵢ − Fc,i·tanh(θ̇ᵢ/ε) − stopᵢ(θ, θ̇) + (Jᵀ·F_ext)ᵢ
//!
//! The structure is the paper's model (so the controller's DOB/RFOB model is "right" in form);
//! the numbers are Table I perturbed per seed, plus what Table I leaves out: Coulomb friction on
//! every joint, a little viscous friction on joints 2 and 3, mechanical end stops, amplifier
//! saturation and encoder quantisation.

use crate::config::PlantVariation;
use rand::Rng;
use shared::kinematics::JointTrig;
use shared::params::{JointVec, PlantParams, JOINTS};

/// Mechanical end stops, a little outside the controller's soft limits, rad.
const STOP_MIN_RAD: JointVec = [-1.25, -0.55, -1.05];
/// Upper mechanical end stops, rad.
const STOP_MAX_RAD: JointVec = [1.25, 1.95, 1.45];
/// End-stop stiffness, N·m/rad, and damping, N·m·s/rad (rubber bumpers).
const STOP_STIFFNESS_NM_RAD: f64 = 8.0;
const STOP_DAMPING_NMS_RAD: f64 = 0.05;

/// The physical parameters of one simulated arm (drawn once per trial).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmParams {
    /// True inertia, kg·m².
    pub inertia_kgm2: JointVec,
    /// True gravity coefficients G1, G2, G3, N·m.
    pub gravity_nm: JointVec,
    /// True viscous friction per joint, N·m·s/rad (joint 1 near Table I's D).
    pub viscous_nms: JointVec,
    /// Coulomb friction level per joint, N·m.
    pub coulomb_nm: JointVec,
    /// tanh regularisation velocity, rad/s.
    pub coulomb_smoothing_rad_s: f64,
    /// Amplifier saturation, N·m.
    pub torque_saturation_nm: f64,
    /// Encoder resolution, rad (0 = ideal).
    pub encoder_resolution_rad: f64,
}

impl ArmParams {
    /// Table I perturbed as `v` asks, drawn from `rng`.
    pub fn draw<R: Rng>(v: &PlantVariation, rng: &mut R) -> Self {
        let nominal = PlantParams::TABLE_I;
        let mut spread = |x: f64| {
            if v.mismatch_fraction > 0.0 {
                x * (1.0 + rng.gen_range(-v.mismatch_fraction..=v.mismatch_fraction))
            } else {
                x
            }
        };
        let inertia_kgm2 = nominal.inertia_kgm2.map(&mut spread);
        let gravity_nm = nominal.gravity_nm.map(&mut spread);
        let d1 = spread(nominal.viscous_friction_nms);
        let mut uniform = |r: [f64; 2]| {
            if r[1] > r[0] {
                rng.gen_range(r[0]..=r[1])
            } else {
                r[0]
            }
        };
        let viscous_nms = [
            d1,
            uniform(v.extra_viscous_nms),
            uniform(v.extra_viscous_nms),
        ];
        let coulomb_nm = [
            uniform(v.coulomb_friction_nm),
            uniform(v.coulomb_friction_nm),
            uniform(v.coulomb_friction_nm),
        ];
        Self {
            inertia_kgm2,
            gravity_nm,
            viscous_nms,
            coulomb_nm,
            coulomb_smoothing_rad_s: v.coulomb_smoothing_rad_s,
            torque_saturation_nm: v.torque_saturation_nm,
            encoder_resolution_rad: v.encoder_resolution_rad,
        }
    }

    /// Gravity load on each joint at `q`, N·m (the paper's form).
    pub fn gravity_torque(&self, q: &JointVec) -> JointVec {
        self.gravity_torque_trig(&JointTrig::of(q))
    }

    /// [`gravity_torque`](Self::gravity_torque) from the joints' sines and cosines.
    #[inline]
    pub fn gravity_torque_trig(&self, t: &JointTrig) -> JointVec {
        let [g1, g2, g3] = self.gravity_nm;
        [0.0, g1 * t.cos[1] + g2 * t.sin[2], g3 * t.sin[2]]
    }
}

/// Angle and velocity of one arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmState {
    /// θ, rad.
    pub theta_rad: JointVec,
    /// θ̇, rad/s.
    pub dtheta_rad_s: JointVec,
}

impl ArmState {
    /// An arm at rest at `theta_rad`.
    pub fn at_rest(theta_rad: JointVec) -> Self {
        Self {
            theta_rad,
            dtheta_rad_s: [0.0; JOINTS],
        }
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.theta_rad
            .iter()
            .chain(&self.dtheta_rad_s)
            .all(|v| v.is_finite())
    }
}

/// Clips a command to the amplifier's range; returns the torque applied and whether any joint
/// clipped. A non-finite command is the caller's business (see `Simulator::step`).
pub fn saturate(params: &ArmParams, command_nm: &JointVec) -> (JointVec, bool) {
    let lim = params.torque_saturation_nm;
    let mut clipped = false;
    let applied = command_nm.map(|t| {
        if t.abs() > lim {
            clipped = true;
        }
        t.clamp(-lim, lim)
    });
    (applied, clipped)
}

/// One semi-implicit Euler sub-step of `dt_s`: velocity from this instant's torques, then the
/// angle from the new velocity (symplectic, so contact springs neither gain nor lose energy
/// artificially). `trig` holds the sines and cosines of `state.theta_rad` (computed once
/// for the tip and the Jacobian of the same instant).
#[inline]
pub fn substep(
    params: &ArmParams,
    state: &mut ArmState,
    trig: &JointTrig,
    motor_nm: &JointVec,
    external_nm: &JointVec,
    dt_s: f64,
) {
    let q = state.theta_rad;
    let dq = state.dtheta_rad_s;
    let gravity = params.gravity_torque_trig(trig);
    // All joints' friction first: the three tanh calls then run back to back and the
    // divisions below overlap instead of each joint waiting for its own call (same operations
    // on the same values, so the same bits).
    let coulomb: JointVec = std::array::from_fn(|j| {
        params.coulomb_nm[j] * (dq[j] / params.coulomb_smoothing_rad_s).tanh()
    });
    for j in 0..JOINTS {
        let stop = if q[j] < STOP_MIN_RAD[j] {
            STOP_STIFFNESS_NM_RAD * (STOP_MIN_RAD[j] - q[j]) - STOP_DAMPING_NMS_RAD * dq[j].min(0.0)
        } else if q[j] > STOP_MAX_RAD[j] {
            STOP_STIFFNESS_NM_RAD * (STOP_MAX_RAD[j] - q[j]) - STOP_DAMPING_NMS_RAD * dq[j].max(0.0)
        } else {
            0.0
        };
        let tau = motor_nm[j] - gravity[j] - params.viscous_nms[j] * dq[j] - coulomb[j]
            + stop
            + external_nm[j];
        state.dtheta_rad_s[j] += dt_s * tau / params.inertia_kgm2[j];
        state.theta_rad[j] += dt_s * state.dtheta_rad_s[j];
    }
}

/// What the encoders report for `theta_rad`: counts times the resolution.
#[inline]
pub fn quantise(params: &ArmParams, theta_rad: &JointVec) -> JointVec {
    let r = params.encoder_resolution_rad;
    if r > 0.0 {
        theta_rad.map(|t| (t / r).round() * r)
    } else {
        *theta_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn params() -> ArmParams {
        ArmParams::draw(
            &PlantVariation::default(),
            &mut ChaCha8Rng::seed_from_u64(1),
        )
    }

    #[test]
    fn draws_stay_within_the_spread() {
        let p = params();
        let n = PlantParams::TABLE_I;
        for j in 0..3 {
            assert!((p.inertia_kgm2[j] / n.inertia_kgm2[j] - 1.0).abs() <= 0.03 + 1e-12);
            assert!((3e-3..=8e-3).contains(&p.coulomb_nm[j]));
        }
    }

    #[test]
    fn gravity_held_exactly_means_no_motion() {
        let p = params();
        let mut s = ArmState::at_rest([0.1, 0.4, 0.3]);
        let hold = p.gravity_torque(&s.theta_rad);
        for _ in 0..10_000 {
            let trig = JointTrig::of(&s.theta_rad);
            substep(&p, &mut s, &trig, &hold, &[0.0; 3], 1e-4);
        }
        assert!(s.dtheta_rad_s.iter().all(|v| v.abs() < 1e-12), "{s:?}");
    }

    #[test]
    fn unheld_arm_falls_and_stops_at_its_end_stop() {
        let p = params();
        let mut s = ArmState::at_rest([0.0, 0.3, 0.3]);
        for _ in 0..50_000 {
            let trig = JointTrig::of(&s.theta_rad);
            substep(&p, &mut s, &trig, &[0.0; 3], &[0.0; 3], 1e-4);
        }
        assert!(s.is_finite());
        assert!(s.theta_rad[1] < STOP_MIN_RAD[1] + 0.1 || s.theta_rad[1] > 0.3);
    }

    #[test]
    fn saturation_and_quantisation() {
        let p = params();
        let (t, c) = saturate(&p, &[1.0, -0.1, -2.0]);
        assert!(c && t == [0.45, -0.1, -0.45]);
        let q = quantise(&p, &[1e-5, 0.1, -0.2]);
        assert_eq!(q[0], 0.0);
        assert!((q[1] - 0.1).abs() <= p.encoder_resolution_rad / 2.0);
    }
}
