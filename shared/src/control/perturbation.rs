//! A random torque added to the slave's reference during teleoperation, so the demonstrations
//! show the person correcting the kind of error a learned policy makes (noise injected into
//! the demonstrator's control, as in DART: Laskey et al., "DART: Noise Injection for Robust
//! Imitation Learning", CoRL 2017).
//!
//! Why the reference and not the plant: a torque the plant receives beside the reference is a
//! disturbance, which the DOB cancels below its 40 rad/s cut-off and the RFOB reports as a
//! reaction, so the model would see its cause in τs. A learned policy's error is in its force
//! command, which the DOB does not cancel (it knows the reference) and the RFOB does not show.
//! Added to τref_s, this torque moves the slave as a force-command error would: the slave
//! leaves the master, the 4ch law pulls the master after it, and the person's hand resists.
//! The recorded master response is then the person's correction, never the perturbation.
//!
//! Per joint: x ← a·x + √(1 − a²)·n, n ~ N(0, 1), a = exp(−T/τc), output rms·x, so the torque
//! is stationary low-pass Gaussian noise of the given rms with correlation time τc.

use crate::params::{JointVec, JOINTS};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// What the perturbation is: its size and how slowly it wanders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerturbationConfig {
    /// rms of the torque on each joint, N·m.
    pub rms_nm: f64,
    /// Correlation time, s.
    pub correlation_time_s: f64,
    /// Seed of the trial (the torque differs from trial to trial, repeats for a seed).
    pub seed: u64,
}

/// The perturbation's state: one AR(1) channel per joint and its random stream.
#[derive(Debug, Clone)]
pub struct SlavePerturbation {
    rms_nm: f64,
    a: f64,
    b: f64,
    x: JointVec,
    rng: ChaCha8Rng,
}

/// Keeps the perturbation's stream apart from the simulator's, which starts from the same seed.
const STREAM: u64 = 0x7065_7274_7572_6221;

impl SlavePerturbation {
    /// Stepped every `period_s`; starts from a draw of the stationary distribution, so the
    /// first second is like every other.
    pub fn new(config: PerturbationConfig, period_s: f64) -> Self {
        let a = (-period_s / config.correlation_time_s).exp();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ STREAM);
        let mut x = [0.0; JOINTS];
        for v in x.iter_mut() {
            *v = StandardNormal.sample(&mut rng);
        }
        Self {
            rms_nm: config.rms_nm,
            a,
            b: (1.0 - a * a).sqrt(),
            x,
            rng,
        }
    }

    /// The torque for the next period, N·m.
    #[inline]
    pub fn step(&mut self) -> JointVec {
        let mut out = [0.0; JOINTS];
        for (x, o) in self.x.iter_mut().zip(out.iter_mut()) {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            *x = self.a * *x + self.b * n;
            *o = self.rms_nm * *x;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draw(config: PerturbationConfig, steps: usize) -> Vec<JointVec> {
        let mut p = SlavePerturbation::new(config, 1e-3);
        (0..steps).map(|_| p.step()).collect()
    }

    const CONFIG: PerturbationConfig = PerturbationConfig {
        rms_nm: 0.004,
        correlation_time_s: 0.2,
        seed: 7,
    };

    #[test]
    fn has_the_rms_and_correlation_time_asked_for() {
        // 200 s: 1000 correlation times, so the rms is within a few per cent.
        let xs = draw(CONFIG, 200_000);
        for j in 0..JOINTS {
            let v: Vec<f64> = xs.iter().map(|x| x[j]).collect();
            let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
            assert!((rms / 0.004 - 1.0).abs() < 0.1, "joint {j}: rms {rms}");
            // The autocorrelation one correlation time (200 steps) apart is 1/e.
            let lag = 200;
            let c = v.iter().zip(&v[lag..]).map(|(a, b)| a * b).sum::<f64>()
                / ((v.len() - lag) as f64 * rms * rms);
            assert!(
                (c - (-1.0f64).exp()).abs() < 0.1,
                "joint {j}: autocorrelation {c}"
            );
        }
    }

    #[test]
    fn repeats_for_a_seed_and_differs_between_seeds_and_joints() {
        let a = draw(CONFIG, 1000);
        assert_eq!(a, draw(CONFIG, 1000));
        let b = draw(PerturbationConfig { seed: 8, ..CONFIG }, 1000);
        assert!(a.iter().zip(&b).all(|(x, y)| x != y));
        assert!(a.iter().all(|x| x[0] != x[1] && x[1] != x[2]));
    }
}
