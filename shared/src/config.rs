//! The system configuration: one TOML file, every key optional, defaults that run the demo.
//! Unknown keys are errors (a typo must not silently fall back to a default).
//!
//! It is the one source of every setting: the supervisor resolves it once and hands it whole
//! to each process (`--config FILE`: it writes the resolved file into the run's `logs/` as
//! `system.toml`), and each process reads its own section; a systemd deployment points every
//! unit at `/etc/bilateral/bilateral.toml`. No process takes a setting as a flag of its own, so
//! a setting has one type, one default (the `Default` impls here, from the constants in
//! [`settings`]) and one place to change it. What a run *is* (task, condition, seed, model,
//! clock, output folder) stays on the command line: it changes from trial to trial.
//!
//! ```toml
//! [hardware]               # the hardware process: the sim, or a real driver
//! program = "/opt/lab/bin/touch-driver"   # default: bilateral-sim beside `bilateral`
//! priority = 70            # SCHED_FIFO (realtime clock only)
//! cpu = 1
//! watchdog_ms = 5.0        # zero torque after this long without a command
//! phase_lead_us = 200.0    # realtime: read the encoders this long before the controller's tick
//! on_failure = "stop-run"  # or "continue": record the death, keep the others running
//!
//! [controller]
//! priority = 80
//! cpu = 1
//! miss_policy = "safe-stop"   # count | degrade | safe-stop
//! miss_run_limit = 50         # consecutive misses that trigger it
//! max_command_age_cycles = 60 # autonomous: a model command older than this → safe stop
//! teleop_slave_perturbation_nm = 0.0    # teleop: rms random torque on the slave's reference
//! teleop_slave_perturbation_time_s = 0.2 # … and its correlation time
//!
//! [inference]
//! priority = 40
//! cpu = 0
//! intra_threads = 1
//! range_margin = 0.5
//!
//! [supervisor]
//! ready_timeout_s = 10.0
//! stop_grace_s = 2.0
//! ```
//!
//! The periods are not configurable: 1 ms control and 20 ms model steps are the paper's, and a
//! model's own step period is checked against its contract; the deadlines are the periods.
//!
//! Restarts: within a trial the supervisor never restarts a process. The controller's safe
//! stop is latched — after a lost peer the slave stays held until a person looks — and a
//! restarted recorder could not continue a gap-free recording; the failure policy decides
//! whether the others run on (`continue`) or stop in order (`stop-run`), and the next trial
//! starts every process afresh. In a deployment systemd restarts units (`Restart=` in deploy/).
//! Paths: every command takes its output folder (`--out`) and model (`--model`) explicitly.

use crate::settings::{self, MissAction, MissPolicy};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What the supervisor does when a child dies during a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OnFailure {
    /// Stop every process in order and fail the run (the default: a trial with a dead
    /// process is not a valid recording).
    #[default]
    StopRun,
    /// Record the death in the report and let the others run to their end (the controller
    /// holds the slave on its own when inference or hardware is gone).
    Continue,
}

/// `[hardware]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HardwareConfig {
    /// The hardware executable; `None`: the sim beside `bilateral`.
    pub program: Option<PathBuf>,
    /// Hardware-side watchdog, ms.
    pub watchdog_ms: f64,
    /// Realtime: read the encoders this long before the controller's next tick, µs
    /// (`--phase-lead-us`, passed only when set; unset: the driver's own default, 200 µs for
    /// drivers built on the kit). 0: right after the torques are written, so the controller
    /// steps on a sample one period old.
    pub phase_lead_us: Option<f64>,
    /// SCHED_FIFO priority in realtime runs.
    pub priority: i32,
    /// CPU core to pin to.
    pub cpu: Option<usize>,
    /// What a death of this process does to the run.
    pub on_failure: OnFailure,
    /// Extra command-line arguments (test-only fault injection, driver options).
    pub args: Vec<String>,
}

impl Default for HardwareConfig {
    fn default() -> Self {
        Self {
            program: None,
            watchdog_ms: settings::HARDWARE_WATCHDOG_MS,
            phase_lead_us: None,
            priority: settings::HARDWARE_PRIORITY,
            cpu: None,
            on_failure: OnFailure::StopRun,
            args: Vec::new(),
        }
    }
}

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// `count`, `degrade` or `safe-stop`.
    pub miss_policy: MissAction,
    /// Consecutive misses that trigger the policy.
    pub miss_run_limit: u32,
    /// Autonomous: model command age that latches safe stop, cycles.
    pub max_command_age_cycles: u64,
    /// Teleoperation: rms of a random torque added to the slave's reference on every joint,
    /// N·m (0: none, the default; `shared::control::perturbation`). Demonstrations recorded
    /// with it show the person correcting the errors a learned force command makes.
    pub teleop_slave_perturbation_nm: f64,
    /// Teleoperation: that torque's correlation time, s.
    pub teleop_slave_perturbation_time_s: f64,
    /// SCHED_FIFO priority in realtime runs.
    pub priority: i32,
    /// CPU core to pin to.
    pub cpu: Option<usize>,
    /// What a death of this process does to the run.
    pub on_failure: OnFailure,
    /// Extra command-line arguments (test-only fault injection, driver options).
    pub args: Vec<String>,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            miss_policy: MissPolicy::DEFAULT.action,
            miss_run_limit: MissPolicy::DEFAULT.run_limit,
            max_command_age_cycles: settings::MAX_COMMAND_AGE_CYCLES,
            teleop_slave_perturbation_nm: 0.0,
            teleop_slave_perturbation_time_s: 0.2,
            priority: settings::CONTROLLER_PRIORITY,
            cpu: None,
            on_failure: OnFailure::StopRun,
            args: Vec::new(),
        }
    }
}

/// `[inference]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InferenceSection {
    /// ONNX Runtime intra-op threads.
    pub intra_threads: usize,
    /// Allowed excursion beyond the trained range, fraction of the range.
    pub range_margin: f64,
    /// SCHED_FIFO priority in realtime runs.
    pub priority: i32,
    /// CPU core to pin to.
    pub cpu: Option<usize>,
    /// What a death of this process does to the run.
    pub on_failure: OnFailure,
    /// Extra command-line arguments (test-only fault injection, driver options).
    pub args: Vec<String>,
}

impl Default for InferenceSection {
    fn default() -> Self {
        Self {
            intra_threads: settings::INTRA_THREADS,
            range_margin: settings::RANGE_MARGIN,
            priority: settings::INFERENCE_PRIORITY,
            cpu: None,
            on_failure: OnFailure::StopRun,
            args: Vec::new(),
        }
    }
}

/// `[recorder]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderSection {
    /// What a death of the recorder does to the run.
    pub on_failure: OnFailure,
    /// Extra command-line arguments.
    pub args: Vec<String>,
}

/// `[supervisor]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorSection {
    /// Seconds a process may take to say READY.
    pub ready_timeout_s: f64,
    /// Seconds between SIGTERM and SIGKILL when stopping.
    pub stop_grace_s: f64,
    /// Lockstep sets start fresh processes for every trial instead of running the set's
    /// trials through one set of processes (slower; realtime sets always do, see
    /// docs/operations.md).
    pub processes_per_trial: bool,
}

impl Default for SupervisorSection {
    fn default() -> Self {
        Self {
            ready_timeout_s: 10.0,
            stop_grace_s: 2.0,
            processes_per_trial: false,
        }
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SystemConfig {
    /// The hardware process.
    pub hardware: HardwareConfig,
    /// The controller.
    pub controller: ControllerSection,
    /// The inference process.
    pub inference: InferenceSection,
    /// The recorder.
    pub recorder: RecorderSection,
    /// The supervisor itself.
    pub supervisor: SupervisorSection,
}

/// Why a config file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read the config {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// The TOML is malformed or has an unknown key or a wrong type.
    #[error("config {}: {reason}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What the parser said (line, key).
        reason: String,
    },
    /// A value is out of its range.
    #[error("config {}: {key} = {value}: {reason}", path.display())]
    Value {
        /// The file.
        path: PathBuf,
        /// The key.
        key: &'static str,
        /// The value.
        value: String,
        /// Why.
        reason: &'static str,
    },
}

/// The name of the resolved configuration the supervisor writes into a run's `logs/` and
/// hands to every process (`--config logs/system.toml`).
pub const RESOLVED_FILE_NAME: &str = "system.toml";

impl SystemConfig {
    /// The configuration a process runs with: `path`'s, or the defaults without one.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, ConfigError> {
        path.map_or_else(|| Ok(Self::default()), Self::load)
    }

    /// Where a process's settings came from, for its log: the file, or "the defaults".
    pub fn source(path: Option<&Path>) -> String {
        path.map_or_else(|| "the defaults".into(), |p| p.display().to_string())
    }

    /// The whole configuration as TOML, every key written out (unset optional keys, such as
    /// `cpu`, are left out and read back as unset).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("every field of the configuration is TOML")
    }

    /// Writes the resolved configuration to `dir/system.toml` for the processes to read, and
    /// returns its path; it stays beside their logs as the record of what they ran with.
    pub fn write_resolved(&self, dir: &Path) -> std::io::Result<PathBuf> {
        let path = dir.join(RESOLVED_FILE_NAME);
        let text = format!(
            "# The configuration every process of this run read (its own section): resolved by\n\
             # the supervisor from its file and the defaults.\n{}",
            self.to_toml()
        );
        std::fs::write(&path, text)?;
        Ok(path)
    }

    /// Reads and checks `path`.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(path, &text)
    }

    /// Parses and checks TOML text (`path` names it in errors).
    pub fn parse(path: &Path, text: &str) -> Result<Self, ConfigError> {
        let c: Self = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let bad = |key, value: String, reason| ConfigError::Value {
            path: path.to_path_buf(),
            key,
            value,
            reason,
        };
        if c.controller.miss_run_limit == 0 {
            return Err(bad(
                "controller.miss_run_limit",
                "0".into(),
                "must be at least 1",
            ));
        }
        // Values that would switch a protection off are refused with the allowed range.
        let age = c.controller.max_command_age_cycles;
        if !(1..=settings::MAX_COMMAND_AGE_CYCLES_LIMIT).contains(&age) {
            return Err(bad(
                "controller.max_command_age_cycles",
                age.to_string(),
                "must be 1 … 1000 cycles (1 s): a larger age turns the stale-command safe stop off",
            ));
        }
        let perturbation = c.controller.teleop_slave_perturbation_nm;
        if !(perturbation.is_finite() && (0.0..=0.05).contains(&perturbation)) {
            return Err(bad(
                "controller.teleop_slave_perturbation_nm",
                perturbation.to_string(),
                "must be 0 … 0.05 N·m (a few mN·m is what a learned force command misses by)",
            ));
        }
        let time = c.controller.teleop_slave_perturbation_time_s;
        if !(time.is_finite() && (0.005..=5.0).contains(&time)) {
            return Err(bad(
                "controller.teleop_slave_perturbation_time_s",
                time.to_string(),
                "must be 0.005 … 5 s",
            ));
        }
        let margin = c.inference.range_margin;
        if !(margin.is_finite() && (0.0..=settings::RANGE_MARGIN_LIMIT).contains(&margin)) {
            return Err(bad(
                "inference.range_margin",
                margin.to_string(),
                "must be 0 … 2 (a fraction of the trained range): a larger or non-finite margin turns the out-of-range check off",
            ));
        }
        for (key, p) in [
            ("hardware.priority", c.hardware.priority),
            ("controller.priority", c.controller.priority),
            ("inference.priority", c.inference.priority),
        ] {
            if !(1..=99).contains(&p) {
                return Err(bad(key, p.to_string(), "SCHED_FIFO priorities are 1 … 99"));
            }
        }
        if !(c.hardware.watchdog_ms > 0.0 && c.hardware.watchdog_ms <= 1000.0) {
            return Err(bad(
                "hardware.watchdog_ms",
                c.hardware.watchdog_ms.to_string(),
                "must be in (0, 1000] ms",
            ));
        }
        if let Some(lead) = c
            .hardware
            .phase_lead_us
            .filter(|l| !(0.0..=settings::MAX_PHASE_LEAD_US).contains(l))
        {
            return Err(bad(
                "hardware.phase_lead_us",
                lead.to_string(),
                "must be in [0, 800] µs (0: read right after the torques are written)",
            ));
        }
        if c.supervisor.ready_timeout_s <= 0.0 || c.supervisor.stop_grace_s <= 0.0 {
            return Err(bad(
                "supervisor.ready_timeout_s",
                c.supervisor.ready_timeout_s.to_string(),
                "timeouts must be positive",
            ));
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_example_is_the_defaults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/bilateral.example.toml");
        assert_eq!(SystemConfig::load(&path).unwrap(), SystemConfig::default());
    }

    #[test]
    fn the_resolved_file_reads_back_as_the_same_configuration() {
        let mut c = SystemConfig::default();
        c.controller.miss_policy = MissAction::Count;
        c.controller.miss_run_limit = 7;
        c.controller.cpu = Some(1);
        c.hardware.phase_lead_us = Some(0.0);
        c.hardware.program = Some(PathBuf::from("/opt/lab/driver"));
        c.inference.range_margin = 0.25;
        c.hardware.args = vec!["--device".into(), "Left".into()];
        let dir = std::env::temp_dir().join(format!("config-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for c in [SystemConfig::default(), c] {
            let path = c.write_resolved(&dir).unwrap();
            assert_eq!(path.file_name().unwrap(), RESOLVED_FILE_NAME);
            assert_eq!(SystemConfig::load(&path).unwrap(), c);
        }
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(
            SystemConfig::load_or_default(None).unwrap(),
            SystemConfig::default()
        );
    }

    #[test]
    fn an_empty_file_gives_the_defaults() {
        let c = SystemConfig::parse(Path::new("c.toml"), "").unwrap();
        assert_eq!(c, SystemConfig::default());
        assert_eq!(c.controller.priority, 80);
        assert_eq!(c.controller.miss_policy, MissAction::SafeStop);
    }

    #[test]
    fn sections_override_and_typos_are_errors() {
        let c = SystemConfig::parse(
            Path::new("c.toml"),
            "[controller]\npriority = 90\ncpu = 1\nmiss_policy = \"count\"\n[inference]\non_failure = \"continue\"\n",
        )
        .unwrap();
        assert_eq!(c.controller.priority, 90);
        assert_eq!(c.controller.cpu, Some(1));
        assert_eq!(c.inference.on_failure, OnFailure::Continue);
        let e = SystemConfig::parse(Path::new("c.toml"), "[controller]\npriorty = 90\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.toml") && e.contains("priorty"), "{e}");
        let e = SystemConfig::parse(Path::new("c.toml"), "[controller]\npriority = 120\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("controller.priority = 120"), "{e}");
        let e = SystemConfig::parse(
            Path::new("c.toml"),
            "[controller]\nmiss_policy = \"panic\"\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("panic") && e.contains("safe-stop"), "{e}");
        let c = SystemConfig::parse(Path::new("c.toml"), "[hardware]\nphase_lead_us = 0.0\n");
        assert_eq!(c.unwrap().hardware.phase_lead_us, Some(0.0));
        let e = SystemConfig::parse(Path::new("c.toml"), "[hardware]\nphase_lead_us = 900.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("hardware.phase_lead_us = 900"), "{e}");
        // A protection cannot be configured away.
        for (text, key) in [
            (
                "[inference]\nrange_margin = nan\n",
                "inference.range_margin = NaN",
            ),
            (
                "[inference]\nrange_margin = 1000.0\n",
                "inference.range_margin = 1000",
            ),
            (
                "[controller]\nmax_command_age_cycles = 100000000\n",
                "controller.max_command_age_cycles = 100000000",
            ),
            (
                "[controller]\nmax_command_age_cycles = 0\n",
                "controller.max_command_age_cycles = 0",
            ),
            (
                "[controller]\nteleop_slave_perturbation_nm = 0.5\n",
                "controller.teleop_slave_perturbation_nm = 0.5",
            ),
            (
                "[controller]\nteleop_slave_perturbation_time_s = 0\n",
                "controller.teleop_slave_perturbation_time_s = 0",
            ),
        ] {
            let e = SystemConfig::parse(Path::new("c.toml"), text)
                .unwrap_err()
                .to_string();
            assert!(e.contains(key) && e.contains("must be"), "{e}");
        }
    }
}
