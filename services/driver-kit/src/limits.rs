//! Torque limits: the clamp between the command and the device. Pure, no I/O.

use crate::device::Torques;
use shared::params::JointVec;

/// The largest torque the device may see per joint, N·m (absolute value).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLimits {
    /// Master τ1..τ3 limit, N·m (> 0).
    pub master_nm: JointVec,
    /// Slave τ1..τ3 limit, N·m (> 0).
    pub slave_nm: JointVec,
}

impl TorqueLimits {
    /// The default: 0.45 N·m per joint, a Touch's peak (≈ 3.3 N at ≈ 0.135 m); the
    /// controller's own limit (0.40 N·m) is below it.
    pub const TOUCH: Self = Self::uniform(0.45);

    /// The same limit on every joint of both robots.
    pub const fn uniform(nm: f64) -> Self {
        Self {
            master_nm: [nm; 3],
            slave_nm: [nm; 3],
        }
    }

    /// `requested` clamped per joint; a robot with any non-finite torque gets zero on all
    /// its joints. Returns the torques and whether anything was clamped or zeroed.
    #[inline]
    pub fn apply(&self, master_nm: &JointVec, slave_nm: &JointVec) -> (Torques, bool) {
        let (master, m) = clamp(master_nm, &self.master_nm);
        let (slave, s) = clamp(slave_nm, &self.slave_nm);
        (
            Torques {
                master_nm: master,
                slave_nm: slave,
            },
            m || s,
        )
    }
}

impl Default for TorqueLimits {
    fn default() -> Self {
        Self::TOUCH
    }
}

#[inline]
fn clamp(t: &JointVec, lim: &JointVec) -> (JointVec, bool) {
    if !t.iter().all(|v| v.is_finite()) {
        return ([0.0; 3], true);
    }
    let mut out = *t;
    let mut hit = false;
    for j in 0..3 {
        if out[j].abs() > lim[j] {
            hit = true;
            out[j] = out[j].clamp(-lim[j], lim[j]);
        }
    }
    (out, hit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamps_per_joint_and_zeroes_non_finite() {
        let lim = TorqueLimits {
            master_nm: [0.1, 0.2, 0.3],
            slave_nm: [0.45; 3],
        };
        let (t, hit) = lim.apply(&[0.05, -0.5, 0.3], &[0.0, 0.1, -0.2]);
        assert!(hit);
        assert_eq!(t.master_nm, [0.05, -0.2, 0.3]);
        assert_eq!(t.slave_nm, [0.0, 0.1, -0.2]);
        let (t, hit) = lim.apply(&[0.01, 0.0, 0.0], &[f64::NAN, 0.1, 0.1]);
        assert!(hit);
        assert_eq!(t.master_nm, [0.01, 0.0, 0.0]);
        assert_eq!(t.slave_nm, [0.0; 3]);
        let (_, hit) = lim.apply(&[0.1, 0.2, 0.3], &[0.45, -0.45, 0.0]);
        assert!(!hit, "a torque at the limit is not clamped");
    }
}
