//! Touch (Phantom Omni) forward and inverse kinematics and the tip Jacobian.
//!
//! World frame: x to the operator's right, y away from the base (depth), z up from the table.
//! θ3 is absolute (measured from the vertical), as the Touch reports it:
//! r = l1·cos θ2 + l2·sin θ3, x = −r·sin θ1, y = r·cos θ1, z = l1·sin θ2 − l2·cos θ3 + h0.

use crate::params::JointVec;
use nalgebra::{Matrix3, Vector3};

/// Link lengths and the base height of a Touch-like arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TouchKinematics {
    /// Upper-arm length l1, m.
    pub l1_m: f64,
    /// Forearm length (to the tool tip) l2, m.
    pub l2_m: f64,
    /// Height of the shoulder axis above the table, m.
    pub base_height_m: f64,
}

/// Why a tip position has no joint solution.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The point is farther than l1 + l2 (or nearer than |l1 − l2|) from the shoulder.
    #[error("tip position is out of reach: {distance_m:.4} m from the shoulder, reach is {min_m:.4}..{max_m:.4} m")]
    OutOfReach {
        /// Distance of the target from the shoulder axis, m.
        distance_m: f64,
        /// Nearest reachable distance, m.
        min_m: f64,
        /// Farthest reachable distance, m.
        max_m: f64,
    },
}

/// Sine and cosine of each joint angle, computed once where several functions of the same
/// angles are needed (the simulator evaluates tip, Jacobian and gravity ten times a period per
/// arm). The values are those of `f64::sin_cos`, so every result stays bit for bit the same.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTrig {
    /// sin θᵢ.
    pub sin: JointVec,
    /// cos θᵢ.
    pub cos: JointVec,
}

impl JointTrig {
    /// The sines and cosines of `q`.
    #[inline]
    pub fn of(q: &JointVec) -> Self {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s3, c3) = q[2].sin_cos();
        Self {
            sin: [s1, s2, s3],
            cos: [c1, c2, c3],
        }
    }
}

impl TouchKinematics {
    /// The geometry every simulated Touch uses.
    pub const TOUCH: Self = Self {
        l1_m: 0.135,
        l2_m: 0.135,
        base_height_m: 0.16,
    };

    /// Horizontal reach r of the tip from the base axis, m.
    #[inline]
    fn reach(&self, t: &JointTrig) -> f64 {
        self.l1_m * t.cos[1] + self.l2_m * t.sin[2]
    }

    /// Tool-tip position, m.
    pub fn forward(&self, q: &JointVec) -> Vector3<f64> {
        self.forward_trig(&JointTrig::of(q))
    }

    /// [`forward`](Self::forward) from the joints' sines and cosines.
    #[inline]
    pub fn forward_trig(&self, t: &JointTrig) -> Vector3<f64> {
        let r = self.reach(t);
        Vector3::new(
            -r * t.sin[0],
            r * t.cos[0],
            self.l1_m * t.sin[1] - self.l2_m * t.cos[2] + self.base_height_m,
        )
    }

    /// Tip Jacobian ∂p/∂θ (3×3). Tip forces F enter the joints as τ = Jᵀ·F.
    pub fn jacobian(&self, q: &JointVec) -> Matrix3<f64> {
        self.jacobian_trig(&JointTrig::of(q))
    }

    /// [`jacobian`](Self::jacobian) from the joints' sines and cosines.
    #[inline]
    pub fn jacobian_trig(&self, t: &JointTrig) -> Matrix3<f64> {
        let [s1, s2, s3] = t.sin;
        let [c1, c2, c3] = t.cos;
        let r = self.reach(t);
        let (l1, l2) = (self.l1_m, self.l2_m);
        Matrix3::new(
            -r * c1,
            l1 * s2 * s1,
            -l2 * c3 * s1,
            -r * s1,
            -l1 * s2 * c1,
            l2 * c3 * c1,
            0.0,
            l1 * c2,
            l2 * s3,
        )
    }

    /// Joint torques that a force `force_n` at the tip produces, N·m.
    pub fn tip_force_to_torque(&self, q: &JointVec, force_n: &Vector3<f64>) -> JointVec {
        let tau = self.jacobian(q).transpose() * force_n;
        [tau[0], tau[1], tau[2]]
    }

    /// Joint angles that put the tip at `p` (elbow-up branch, as a Touch is built).
    pub fn inverse(&self, p: &Vector3<f64>) -> Result<JointVec, IkError> {
        let (l1, l2) = (self.l1_m, self.l2_m);
        let theta1 = (-p.x).atan2(p.y);
        let r = p.x.hypot(p.y);
        let zr = p.z - self.base_height_m;
        let d = r.hypot(zr);
        let (min_m, max_m) = ((l1 - l2).abs(), l1 + l2);
        if d > max_m || d < min_m || d == 0.0 {
            return Err(IkError::OutOfReach {
                distance_m: d,
                min_m,
                max_m,
            });
        }
        // (r, zr) = l1·(cos θ2, sin θ2) + l2·(cos φ, sin φ) with φ = θ3 − π/2; q = φ − θ2 < 0.
        let cos_q = ((d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
        let q = -cos_q.acos();
        let theta2 = zr.atan2(r) - (l2 * q.sin()).atan2(l1 + l2 * q.cos());
        let theta3 = theta2 + q + std::f64::consts::FRAC_PI_2;
        Ok([theta1, theta2, theta3])
    }
}

impl Default for TouchKinematics {
    fn default() -> Self {
        Self::TOUCH
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: TouchKinematics = TouchKinematics::TOUCH;

    #[test]
    fn home_pose_is_one_forearm_below_the_shoulder() {
        let p = K.forward(&[0.0, 0.0, 0.0]);
        assert!((p - Vector3::new(0.0, 0.135, 0.025)).norm() < 1e-12);
    }

    #[test]
    fn inverse_undoes_forward_over_the_workspace() {
        for &q in &[
            [0.0, 0.0, 0.0],
            [0.3, 0.2, 0.4],
            [-0.5, 0.6, -0.2],
            [0.8, 1.0, 0.9],
        ] {
            let p = K.forward(&q);
            let back = K.inverse(&p).unwrap();
            for j in 0..3 {
                assert!((back[j] - q[j]).abs() < 1e-9, "{q:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let q = [0.3, 0.4, 0.2];
        let jac = K.jacobian(&q);
        let h = 1e-7;
        for j in 0..3 {
            let mut qp = q;
            qp[j] += h;
            let mut qm = q;
            qm[j] -= h;
            let col = (K.forward(&qp) - K.forward(&qm)) / (2.0 * h);
            for i in 0..3 {
                assert!((jac[(i, j)] - col[i]).abs() < 1e-7);
            }
        }
    }

    #[test]
    fn out_of_reach_is_an_error() {
        assert!(matches!(
            K.inverse(&Vector3::new(0.0, 0.5, 0.1)),
            Err(IkError::OutOfReach { .. })
        ));
    }
}
