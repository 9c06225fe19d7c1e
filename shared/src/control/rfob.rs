//! Reaction force observer: the external torque on each joint, without a force sensor.
//! τres = g/(s + g)·(τmotor − J·θ̈ − load(θ, θ̇)), with load = D·θ̇1, G1·cos θ2 + G2·sin θ3,
//! G3·sin θ3 (PAPER-NOTES, RFOB). The friction and gravity models are subtracted inside the
//! low-pass, as a standard RFOB does; below its cut-off this equals τ̂dis − load of the paper.
//!
//! Sign: τres is the torque the robot's joint feels from outside, as the DOB sees it
//! (a disturbance): a person pushing the master tip with force F gives τres ≈ −Jᵀ·F.

use super::filter::LowPass;
use crate::params::{JointVec, PlantParams, JOINTS};

/// Reaction force observer for one robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReactionForceObserver {
    plant: PlantParams,
    cutoff_rad_s: f64,
    filters: [LowPass; JOINTS],
    estimate_nm: JointVec,
}

impl ReactionForceObserver {
    /// A resting observer with zero reaction.
    pub fn new(plant: PlantParams, cutoff_rad_s: f64, period_s: f64) -> Self {
        Self {
            plant,
            cutoff_rad_s,
            filters: [LowPass::new(cutoff_rad_s, period_s, 0.0); JOINTS],
            estimate_nm: [0.0; JOINTS],
        }
    }

    /// One update from last period's motor torque and this cycle's angle and velocity.
    #[inline]
    pub fn step(
        &mut self,
        applied_torque_nm: &JointVec,
        theta_rad: &JointVec,
        velocity_rad_s: &JointVec,
    ) -> JointVec {
        let load = self.plant.modelled_load(theta_rad, velocity_rad_s);
        for j in 0..JOINTS {
            let gjv = self.cutoff_rad_s * self.plant.inertia_kgm2[j] * velocity_rad_s[j];
            self.estimate_nm[j] = self.filters[j].step(applied_torque_nm[j] + gjv - load[j]) - gjv;
        }
        self.estimate_nm
    }

    /// The latest reaction torque τres, N·m.
    pub fn estimate(&self) -> JointVec {
        self.estimate_nm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_alone_is_no_reaction() {
        let p = PlantParams::TABLE_I;
        let theta = [0.1, 0.4, 0.3];
        let mut rfob = ReactionForceObserver::new(p, 40.0, 1e-3);
        let hold = p.gravity_torque(&theta);
        let mut est = [1.0; 3];
        for _ in 0..400 {
            est = rfob.step(&hold, &theta, &[0.0; 3]);
        }
        assert!(est.iter().all(|v| v.abs() < 1e-6), "{est:?}");
    }

    #[test]
    fn a_push_held_by_the_motor_is_measured() {
        // The motor holds the joint still against gravity plus an external push of −0.05 N·m.
        let p = PlantParams::TABLE_I;
        let theta = [0.0, 0.5, 0.2];
        let mut rfob = ReactionForceObserver::new(p, 40.0, 1e-3);
        let g = p.gravity_torque(&theta);
        let motor = [0.05, g[1] + 0.05, g[2]];
        let mut est = [0.0; 3];
        for _ in 0..400 {
            est = rfob.step(&motor, &theta, &[0.0; 3]);
        }
        assert!((est[0] - 0.05).abs() < 1e-6 && (est[1] - 0.05).abs() < 1e-6);
    }
}
