//! Everything the controller computes for one robot from its encoder angles: θ̇ by
//! pseudo-differentiation, τ̂dis by the DOB and τres by the RFOB.

use super::bilateral::Response;
use super::dob::DisturbanceObserver;
use super::pseudo_diff::PseudoDifferentiator;
use super::rfob::ReactionForceObserver;
use crate::params::{ControlGains, JointVec, PlantParams, CONTROL_PERIOD_S, JOINTS};

/// One robot's observers, stepped once per control cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotObserver {
    differentiators: [PseudoDifferentiator; JOINTS],
    dob: DisturbanceObserver,
    rfob: ReactionForceObserver,
}

/// What [`RobotObserver::step`] estimated this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Observation {
    /// θ, θ̇, τres.
    pub response: Response,
    /// τ̂dis, N·m (added to the torque reference: acceleration control).
    pub disturbance_nm: JointVec,
}

impl RobotObserver {
    /// Observers for a robot resting at `theta0`; the DOB starts at the modelled gravity there.
    pub fn new(plant: PlantParams, gains: ControlGains, theta0: JointVec) -> Self {
        let t = CONTROL_PERIOD_S;
        Self {
            differentiators: theta0
                .map(|q| PseudoDifferentiator::new(gains.pseudo_diff_cutoff_rad_s, t, q)),
            dob: DisturbanceObserver::new(
                plant.inertia_kgm2,
                gains.dob_cutoff_rad_s,
                t,
                plant.gravity_torque(&theta0),
            ),
            rfob: ReactionForceObserver::new(plant, gains.rfob_cutoff_rad_s, t),
        }
    }

    /// One cycle: this cycle's angles and the motor torque applied during the last period.
    #[inline]
    pub fn step(&mut self, theta_rad: &JointVec, applied_torque_nm: &JointVec) -> Observation {
        let mut dtheta = [0.0; JOINTS];
        for j in 0..JOINTS {
            dtheta[j] = self.differentiators[j].step(theta_rad[j]);
        }
        let disturbance_nm = self.dob.step(applied_torque_nm, &dtheta);
        let tau = self.rfob.step(applied_torque_nm, theta_rad, &dtheta);
        Observation {
            response: Response {
                theta_rad: *theta_rad,
                dtheta_rad_s: dtheta,
                tau_nm: tau,
            },
            disturbance_nm,
        }
    }
}
