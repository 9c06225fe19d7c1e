//! The types and defaults of the settings in the system configuration ([`crate::config`]),
//! which the supervisor hands whole to every process: one type and one default each, defined
//! here once (the configuration's `Default`, the deployment's units, checked by
//! `tests/tests/deploy.rs`, and deploy/bilateral.example.toml, checked by `config`'s tests).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// What a run of consecutive deadline misses does (realtime controller).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MissAction {
    /// Count and report only (the hardware watchdog and the torque limits keep it safe).
    Count,
    /// Halve the 4ch gains until 1000 cycles in a row are on time again.
    Degrade,
    /// Latch the safe stop.
    #[default]
    SafeStop,
}

impl MissAction {
    /// The name in the TOML file and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Count => "count",
            Self::Degrade => "degrade",
            Self::SafeStop => "safe-stop",
        }
    }
}

impl fmt::Display for MissAction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A miss action that is none of `count`, `degrade`, `safe-stop`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown miss policy {0:?}: expected count, degrade or safe-stop")]
pub struct UnknownMissAction(pub String);

impl FromStr for MissAction {
    type Err = UnknownMissAction;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [Self::Count, Self::Degrade, Self::SafeStop]
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownMissAction(s.to_string()))
    }
}

/// The deadline-miss policy of the realtime controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MissPolicy {
    /// What to do.
    pub action: MissAction,
    /// After this many consecutive misses (at least 1; 0 counts as 1).
    pub run_limit: u32,
}

impl MissPolicy {
    /// The default: safe stop after 50 consecutive misses.
    pub const DEFAULT: Self = Self {
        action: MissAction::SafeStop,
        run_limit: 50,
    };
}

impl Default for MissPolicy {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Autonomous mode: a model command older than this many control cycles latches safe stop.
pub const MAX_COMMAND_AGE_CYCLES: u64 = 60;
/// Largest model-command age a configuration may allow, cycles: 1 s of the slave following a
/// command nobody renews is the most any run may tolerate (beyond it the protection is off).
pub const MAX_COMMAND_AGE_CYCLES_LIMIT: u64 = 1000;
/// Largest range margin a configuration may allow (fraction of the trained range a prediction
/// may leave it by): beyond twice the range the out-of-range check protects nothing.
pub const RANGE_MARGIN_LIMIT: f64 = 2.0;
/// Largest hardware phase lead a configuration may set, µs: the encoder read must come after
/// the previous command was written (one 1 ms period less the command's own margin).
pub const MAX_PHASE_LEAD_US: f64 = 800.0;

/// How far outside its trained range, as a fraction of the range, a model's prediction may
/// lie before inference refuses it.
pub const RANGE_MARGIN: f64 = 0.5;
/// ONNX Runtime intra-op threads of the inference process (one: a 6 × 50 LSTM step is
/// ≈ 40 µs, and more threads only add wake-ups).
pub const INTRA_THREADS: usize = 1;

/// SCHED_FIFO priority of the controller in realtime runs (the highest of the three).
pub const CONTROLLER_PRIORITY: i32 = 80;
/// SCHED_FIFO priority of the hardware process in realtime runs.
pub const HARDWARE_PRIORITY: i32 = 70;
/// SCHED_FIFO priority of the inference process in realtime runs: below the controller, the
/// hardware and the kernel's threaded interrupts (50) — a 20 ms model step must not delay an
/// interrupt the hardware waits for (deploy/bilateral-inference.service, the same value).
pub const INFERENCE_PRIORITY: i32 = 40;

/// The hardware's watchdog: zero torque after this long without a command, ms.
pub const HARDWARE_WATCHDOG_MS: f64 = 5.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn miss_actions_read_back_their_names() {
        for a in [MissAction::Count, MissAction::Degrade, MissAction::SafeStop] {
            assert_eq!(a.to_string().parse::<MissAction>(), Ok(a));
        }
        let e = "panic".parse::<MissAction>().unwrap_err().to_string();
        assert!(e.contains("expected count, degrade or safe-stop"), "{e}");
        assert_eq!(MissPolicy::default().action, MissAction::default());
    }
}
