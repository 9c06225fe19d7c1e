//! First-order low-pass g/(s + g), discretised by backward (implicit) Euler at period T:
//! y_k = (y_{k−1} + g·T·u_k) / (1 + g·T).
//!
//! Why backward Euler: it is unconditionally stable, its step response is monotone (encoder
//! quantisation steps do not ring, unlike Tustin's pole at −(1 − gT/2)/(1 + gT/2) paired with a
//! direct feed-through), and at g·T = 0.04 (40 rad/s, 1 ms) its extra phase lag at the cut-off is
//! ω·T/2 ≈ 1.1°, which is negligible against the loop's own 1 ms delay. Every filter in this
//! crate (pseudo-differentiation, DOB, RFOB) uses this one rule so their outputs are consistent.

/// One first-order low-pass channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass {
    g_t: f64,
    y: f64,
}

impl LowPass {
    /// A filter with cut-off `cutoff_rad_s`, sampled every `period_s`, starting at `initial`.
    pub fn new(cutoff_rad_s: f64, period_s: f64, initial: f64) -> Self {
        Self {
            g_t: cutoff_rad_s * period_s,
            y: initial,
        }
    }

    /// Feeds one input sample and returns the new output.
    #[inline]
    pub fn step(&mut self, u: f64) -> f64 {
        self.y = (self.y + self.g_t * u) / (1.0 + self.g_t);
        self.y
    }

    /// The current output.
    #[inline]
    pub fn output(&self) -> f64 {
        self.y
    }

    /// Forces the output (and so the state) to `y`.
    pub fn reset(&mut self, y: f64) {
        self.y = y;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_response_reaches_63_percent_at_one_time_constant() {
        let mut f = LowPass::new(40.0, 1e-3, 0.0);
        let mut y = 0.0;
        for _ in 0..25 {
            y = f.step(1.0);
        }
        // 25 ms = 1/g; backward Euler lands within 2 % of 1 − e⁻¹.
        assert!((y - (1.0 - (-1.0f64).exp())).abs() < 0.02, "{y}");
    }

    #[test]
    fn step_response_is_monotone() {
        let mut f = LowPass::new(40.0, 1e-3, 0.0);
        let mut prev = 0.0;
        for _ in 0..500 {
            let y = f.step(1.0);
            assert!(y >= prev && y <= 1.0);
            prev = y;
        }
    }
}
