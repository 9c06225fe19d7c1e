//! Pseudo-differentiation θ̇ = g·s/(s + g)·θ, backward Euler (see `filter`):
//! v_k = (v_{k−1} + g·(θ_k − θ_{k−1})) / (1 + g·T).

/// Velocity estimate of one joint from its encoder angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PseudoDifferentiator {
    cutoff_rad_s: f64,
    g_t: f64,
    previous_theta: f64,
    velocity: f64,
}

impl PseudoDifferentiator {
    /// A differentiator that assumes the joint rests at `theta0` (rad).
    pub fn new(cutoff_rad_s: f64, period_s: f64, theta0: f64) -> Self {
        Self {
            cutoff_rad_s,
            g_t: cutoff_rad_s * period_s,
            previous_theta: theta0,
            velocity: 0.0,
        }
    }

    /// Feeds the angle measured this cycle (rad); returns the velocity estimate (rad/s).
    #[inline]
    pub fn step(&mut self, theta: f64) -> f64 {
        self.velocity =
            (self.velocity + self.cutoff_rad_s * (theta - self.previous_theta)) / (1.0 + self.g_t);
        self.previous_theta = theta;
        self.velocity
    }

    /// The latest velocity estimate, rad/s.
    pub fn velocity(&self) -> f64 {
        self.velocity
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_converges_to_its_slope() {
        let mut d = PseudoDifferentiator::new(40.0, 1e-3, 0.0);
        let mut v = 0.0;
        for k in 1..=400 {
            v = d.step(0.5 * k as f64 * 1e-3);
        }
        assert!((v - 0.5).abs() < 1e-6, "{v}");
    }

    #[test]
    fn constant_angle_has_zero_velocity() {
        let mut d = PseudoDifferentiator::new(40.0, 1e-3, 0.3);
        for _ in 0..10 {
            assert_eq!(d.step(0.3), 0.0);
        }
    }

    #[test]
    fn sine_above_cutoff_is_attenuated() {
        // At ω = 4g the pseudo-derivative's gain is g·ω/√(ω²+g²) ≈ 0.97 g, far below ω.
        let (g, w) = (40.0, 160.0);
        let mut d = PseudoDifferentiator::new(g, 1e-3, 0.0);
        let mut peak: f64 = 0.0;
        for k in 0..2000 {
            let v = d.step((w * k as f64 * 1e-3).sin());
            if k > 1000 {
                peak = peak.max(v.abs());
            }
        }
        let expected = g * w / (w * w + g * g).sqrt();
        assert!(
            (peak - expected).abs() / expected < 0.05,
            "{peak} vs {expected}"
        );
    }
}
