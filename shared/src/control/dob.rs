//! Disturbance observer: τ̂dis = g/(s + g)·(τmotor − J·θ̈), computed without a second
//! derivative as g/(s + g)·(τmotor + g·J·θ̇) − g·J·θ̇.
//!
//! `τmotor` is the torque applied during the last period (the DOB sees the effect of the
//! previous command in this cycle's velocity), after saturation, so a clipped command does not
//! wind the estimate up.

use super::filter::LowPass;
use crate::params::{JointVec, JOINTS};

/// Disturbance observer for the three joints of one robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceObserver {
    inertia_kgm2: JointVec,
    cutoff_rad_s: f64,
    filters: [LowPass; JOINTS],
    estimate_nm: JointVec,
}

impl DisturbanceObserver {
    /// An observer whose estimate starts at `initial_nm` (e.g. the modelled gravity at rest,
    /// so the arm does not sag while the estimate converges).
    pub fn new(
        inertia_kgm2: JointVec,
        cutoff_rad_s: f64,
        period_s: f64,
        initial_nm: JointVec,
    ) -> Self {
        Self {
            inertia_kgm2,
            cutoff_rad_s,
            filters: initial_nm.map(|v| LowPass::new(cutoff_rad_s, period_s, v)),
            estimate_nm: initial_nm,
        }
    }

    /// One update from last period's motor torque and this cycle's velocity estimate.
    #[inline]
    pub fn step(&mut self, applied_torque_nm: &JointVec, velocity_rad_s: &JointVec) -> JointVec {
        for j in 0..JOINTS {
            let gjv = self.cutoff_rad_s * self.inertia_kgm2[j] * velocity_rad_s[j];
            self.estimate_nm[j] = self.filters[j].step(applied_torque_nm[j] + gjv) - gjv;
        }
        self.estimate_nm
    }

    /// The latest estimate τ̂dis, N·m.
    pub fn estimate(&self) -> JointVec {
        self.estimate_nm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_load_on_a_resting_joint_is_estimated() {
        // Joint at rest, motor pushing 0.1 N·m against an equal load: τdis = 0.1.
        let mut dob = DisturbanceObserver::new([1e-3; 3], 40.0, 1e-3, [0.0; 3]);
        let mut est = [0.0; 3];
        for _ in 0..300 {
            est = dob.step(&[0.1, -0.05, 0.0], &[0.0; 3]);
        }
        assert!((est[0] - 0.1).abs() < 1e-4 && (est[1] + 0.05).abs() < 1e-4);
    }

    #[test]
    fn free_acceleration_is_not_a_disturbance() {
        // τ = J·θ̈ exactly: with θ̇ = a·t the estimate tends to zero.
        let j = 2e-3;
        let a = 3.0;
        let mut dob = DisturbanceObserver::new([j; 3], 40.0, 1e-3, [0.0; 3]);
        let mut est = [1.0; 3];
        for k in 1..=500 {
            let v = a * k as f64 * 1e-3;
            est = dob.step(&[j * a; 3], &[v; 3]);
        }
        assert!(est[0].abs() < 1e-3 * j * a + 1e-9, "{est:?}");
    }
}
