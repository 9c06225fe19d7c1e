//! 4-channel bilateral control law (PAPER-NOTES, eqs. 3–4), per joint:
//! τref_m = −(J/2)·(Kp + Kd·s)(θm − θs) − (Kf/2)·(τm + τs)
//! τref_s = +(J/2)·(Kp + Kd·s)(θm − θs) − (Kf/2)·(τm + τs)
//! The Kd·s term acts on the velocity difference from pseudo-differentiation.
//!
//! Autonomous operation keeps the slave half exactly as it is and replaces the master's response
//! with the model's predicted master state: [`FourChannelLaw::slave_reference`] serves both.

use crate::params::{ControlGains, JointVec, JOINTS};

/// The response values of one robot: angle, velocity and reaction torque per joint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Response {
    /// θres, rad.
    pub theta_rad: JointVec,
    /// θ̇res, rad/s.
    pub dtheta_rad_s: JointVec,
    /// τres, N·m.
    pub tau_nm: JointVec,
}

/// The 4ch law with the gains and inertia it needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FourChannelLaw {
    gains: ControlGains,
    inertia_kgm2: JointVec,
}

impl FourChannelLaw {
    /// The law for a robot pair with nominal inertia `inertia_kgm2`.
    pub fn new(gains: ControlGains, inertia_kgm2: JointVec) -> Self {
        Self {
            gains,
            inertia_kgm2,
        }
    }

    /// Master torque reference τref_m, N·m.
    #[inline]
    pub fn master_reference(&self, master: &Response, slave: &Response) -> JointVec {
        let mut out = [0.0; JOINTS];
        for (j, o) in out.iter_mut().enumerate() {
            *o = -self.position_term(j, master, slave) - self.force_term(j, master, slave);
        }
        out
    }

    /// Slave torque reference τref_s against a command `command` (the master's response in
    /// teleoperation, the model's predicted master state in autonomous operation), N·m.
    #[inline]
    pub fn slave_reference(&self, command: &Response, slave: &Response) -> JointVec {
        let mut out = [0.0; JOINTS];
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.position_term(j, command, slave) - self.force_term(j, command, slave);
        }
        out
    }

    /// (J/2)·(Kp·Δθ + Kd·Δθ̇) of joint `j`.
    #[inline]
    fn position_term(&self, j: usize, master: &Response, slave: &Response) -> f64 {
        let e = master.theta_rad[j] - slave.theta_rad[j];
        let de = master.dtheta_rad_s[j] - slave.dtheta_rad_s[j];
        0.5 * self.inertia_kgm2[j] * (self.gains.kp * e + self.gains.kd * de)
    }

    /// (Kf/2)·(τm + τs) of joint `j`.
    #[inline]
    fn force_term(&self, j: usize, master: &Response, slave: &Response) -> f64 {
        0.5 * self.gains.kf * (master.tau_nm[j] + slave.tau_nm[j])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::PlantParams;

    fn law() -> FourChannelLaw {
        FourChannelLaw::new(ControlGains::TABLE_I, PlantParams::TABLE_I.inertia_kgm2)
    }

    #[test]
    fn synchronised_and_balanced_robots_get_no_reference() {
        let r = Response {
            theta_rad: [0.1, 0.2, 0.3],
            dtheta_rad_s: [0.5; 3],
            tau_nm: [0.02; 3],
        };
        let s = Response {
            tau_nm: [-0.02; 3],
            ..r
        };
        assert_eq!(law().master_reference(&r, &s), [0.0; 3]);
        assert_eq!(law().slave_reference(&r, &s), [0.0; 3]);
    }

    #[test]
    fn a_position_error_pulls_the_robots_together_with_opposite_torques() {
        let m = Response {
            theta_rad: [0.1, 0.0, 0.0],
            ..Default::default()
        };
        let s = Response::default();
        let tm = law().master_reference(&m, &s);
        let ts = law().slave_reference(&m, &s);
        let expected = 0.5 * 2.55e-3 * 121.0 * 0.1;
        assert!((ts[0] - expected).abs() < 1e-12 && (tm[0] + expected).abs() < 1e-12);
    }

    #[test]
    fn an_unbalanced_force_drives_both_robots_the_same_way() {
        let m = Response {
            tau_nm: [0.04, 0.0, 0.0],
            ..Default::default()
        };
        let s = Response::default();
        let tm = law().master_reference(&m, &s);
        let ts = law().slave_reference(&m, &s);
        assert!((tm[0] + 0.02).abs() < 1e-12 && (ts[0] + 0.02).abs() < 1e-12);
    }
}
