//! What a driver run is configured with: validated [`DriverOptions`], and the command-line
//! flags every driver shares ([`DriverArgs`], plus [`TrialArgs`], the trial flags the
//! supervisor passes to any hardware program). The system's settings for the hardware
//! (watchdog, phase lead, priority, CPU) come whole from the system configuration's
//! `[hardware]` section (`--config`, `shared::config`), as for every process.

use crate::limits::TorqueLimits;
use shared::clock::ClockMode;
use shared::config::{ConfigError, SystemConfig};
use shared::params::CONTROL_PERIOD_S;
use shared::realtime::RealtimeRequest;
use std::path::PathBuf;
use std::time::Duration;

/// How [`run`](crate::run()) runs a device. Build it with [`DriverArgs::options`] or by hand.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverOptions {
    /// realtime (follow the controller's 1 ms commands, own clock when they stop) or
    /// lockstep (answer every command, reproducible).
    pub clock: ClockMode,
    /// iceoryx2 prefix of the run.
    pub prefix: String,
    /// Realtime: zero torque when no command came for this long, ns.
    pub watchdog_ns: u64,
    /// Lockstep: give up (exit 1) when no command came for this long.
    pub lockstep_timeout: Duration,
    /// Clamp applied to every command before the device sees it.
    pub limits: TorqueLimits,
    /// Bounded run: the sample of this cycle carries `FLAG_LAST` (also when the device says
    /// [`is_finished`](crate::Device::is_finished)).
    pub last_cycle: Option<u64>,
    /// Realtime: SCHED_FIFO, affinity, locked memory (applied before the ports open).
    pub realtime: RealtimeRequest,
    /// Realtime: read the encoders this long before the controller's next tick, ns (the tick
    /// comes with every command). 0: read right after writing the torques, so the controller
    /// steps on a sample about one period old. With a lead the sample is about `lead` old and
    /// the command is due just after that tick, so the wait sleeps on the command event until
    /// [`COMMAND_SPIN_EARLY_NS`] before the tick and then spins for it until
    /// [`COMMAND_SPIN_MARGIN_NS`] after, before it sleeps on the event again.
    pub phase_lead_ns: u64,
    /// Lockstep: the core to keep to, beside the controller on its own
    /// (`shared::realtime::pin_lockstep`; the supervisor names one per job of a set). `None`:
    /// the `[hardware] cpu` setting, else the second allowed core.
    pub lockstep_cpu: Option<usize>,
}

/// How long before the controller's tick the phased wait starts spinning for its command:
/// about this VM's median timer wake-up, so the hardware is polling when the command lands.
pub const COMMAND_SPIN_EARLY_NS: u64 = 50_000;

/// How long after the controller's tick the phased wait keeps spinning for a command before
/// it sleeps on the event: covers the controller's own wake-up and step (≈ 30 … 100 µs on a
/// 2-vCPU VM). With the early start, at most 200 µs of every 1 ms period.
pub const COMMAND_SPIN_MARGIN_NS: u64 = 150_000;

/// The default phase lead, ns: about twice this VM's p99 wake-up latency, so the sample is
/// there before the tick in all but ≈ 0.5 % of cycles (a late one is counted as stale by the
/// controller and stepped on the next tick; nothing is lost).
pub const DEFAULT_PHASE_LEAD_NS: u64 = 200_000;

/// The largest phase lead, ns: the read must come after the previous command was written
/// (the configuration refuses a larger `phase_lead_us`).
pub const MAX_PHASE_LEAD_NS: u64 = (shared::settings::MAX_PHASE_LEAD_US * 1e3) as u64;

impl DriverOptions {
    /// Defaults for `clock` under `prefix`: 5 ms watchdog, 2 s lockstep timeout, Touch limits,
    /// unbounded, no priority or CPU, memory locked.
    pub fn new(clock: ClockMode, prefix: impl Into<String>) -> Self {
        Self {
            clock,
            prefix: prefix.into(),
            watchdog_ns: 5_000_000,
            lockstep_timeout: Duration::from_secs(2),
            limits: TorqueLimits::TOUCH,
            last_cycle: None,
            realtime: RealtimeRequest {
                fifo_priority: None,
                cpu: None,
                lock_memory: true,
            },
            phase_lead_ns: DEFAULT_PHASE_LEAD_NS,
            lockstep_cpu: None,
        }
    }
}

/// A flag value out of range, or a configuration that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum OptionsError {
    /// The system configuration could not be read or was refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The lockstep timeout must be in (0, 3600] s.
    #[error("--lockstep-timeout-s {0} must be in (0, 3600]")]
    LockstepTimeout(f64),
    /// A torque limit must be finite and in (0, 5] N·m.
    #[error("--max-torque-nm {0:?}: expected one or three comma-separated values in (0, 5] N·m")]
    TorqueLimit(String),
    /// The duration must be in (0, 86400] s.
    #[error("--duration-s {0} must be in (0, 86400]")]
    Duration(f64),
}

/// The flags every driver shares (`#[command(flatten)]` them into the driver's own).
#[derive(Debug, Clone, clap::Args)]
pub struct DriverArgs {
    /// realtime or lockstep.
    #[arg(long, default_value = "lockstep")]
    pub clock: ClockMode,
    /// iceoryx2 prefix of this run (default: $BILATERAL_IOX_PREFIX or "bilateral_").
    #[arg(long)]
    pub prefix: Option<String>,
    /// The system configuration (TOML, `shared::config`): the driver reads its `[hardware]`
    /// section (watchdog, phase lead, priority, CPU). Default: the built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Lockstep: give up if no command arrives for this long, s.
    #[arg(long, default_value_t = 2.0)]
    pub lockstep_timeout_s: f64,
    /// Torque limit, N·m: one value for every joint or three (joints 1,2,3), both robots.
    /// Commands beyond it are clamped before the device sees them.
    #[arg(long, default_value = "0.45")]
    pub max_torque_nm: String,
    /// Lockstep: the core to keep to (the controller keeps to another). Default: the
    /// `[hardware] cpu` setting, else the second core this process may use.
    #[arg(long)]
    pub lockstep_cpu: Option<usize>,
}

impl DriverArgs {
    /// The validated options (the prefix from `--prefix` or the environment).
    pub fn options(&self) -> Result<DriverOptions, OptionsError> {
        // The configuration checks its own ranges (watchdog, phase lead, priority).
        let hardware = SystemConfig::load_or_default(self.config.as_deref())?.hardware;
        tracing::info!(
            "hardware: settings from {}: watchdog {} ms, phase lead {}",
            SystemConfig::source(self.config.as_deref()),
            hardware.watchdog_ms,
            hardware
                .phase_lead_us
                .map_or_else(|| "the driver's default".into(), |us| format!("{us} µs"))
        );
        if !(self.lockstep_timeout_s > 0.0 && self.lockstep_timeout_s <= 3600.0) {
            return Err(OptionsError::LockstepTimeout(self.lockstep_timeout_s));
        }
        let lead_ns = hardware
            .phase_lead_us
            .map_or(DEFAULT_PHASE_LEAD_NS, |us| (us * 1e3).round() as u64);
        let bad = || OptionsError::TorqueLimit(self.max_torque_nm.clone());
        let values: Vec<f64> = self
            .max_torque_nm
            .split(',')
            .map(|v| v.trim().parse::<f64>().map_err(|_| bad()))
            .collect::<Result<_, _>>()?;
        let joints: [f64; 3] = match values[..] {
            [v] => [v; 3],
            [a, b, c] => [a, b, c],
            _ => return Err(bad()),
        };
        if !joints
            .iter()
            .all(|v| v.is_finite() && *v > 0.0 && *v <= 5.0)
        {
            return Err(bad());
        }
        let prefix = self
            .prefix
            .clone()
            .unwrap_or_else(shared::ipc::prefix_from_env);
        Ok(DriverOptions {
            clock: self.clock,
            prefix,
            watchdog_ns: (hardware.watchdog_ms * 1e6) as u64,
            lockstep_timeout: Duration::from_secs_f64(self.lockstep_timeout_s),
            limits: TorqueLimits {
                master_nm: joints,
                slave_nm: joints,
            },
            last_cycle: None,
            realtime: RealtimeRequest {
                fifo_priority: Some(hardware.priority),
                cpu: hardware.cpu,
                lock_memory: true,
            },
            phase_lead_ns: lead_ns,
            lockstep_cpu: self.lockstep_cpu,
        })
    }
}

/// The trial flags the supervisor passes to every hardware program (docs/operations.md).
/// A real driver accepts them so it can be named in `[hardware] program`; only
/// `--duration-s` changes what it does (`FLAG_LAST` at that cycle).
#[derive(Debug, Clone, clap::Args)]
pub struct TrialArgs {
    /// The trial's task (informational for a real driver).
    #[arg(long)]
    pub task: Option<String>,
    /// The trial's condition (informational).
    #[arg(long)]
    pub condition: Option<String>,
    /// The trial's seed (informational).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The trial folder (a driver may write its own files there).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Trial length, s: the sample of cycle round(duration / 1 ms) is the last.
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Nobody at the master (informational).
    #[arg(long)]
    pub no_operator: bool,
}

impl TrialArgs {
    /// The last cycle of the trial, if bounded.
    pub fn last_cycle(&self) -> Result<Option<u64>, OptionsError> {
        match self.duration_s {
            None => Ok(None),
            Some(d) if d.is_finite() && d > 0.0 && d <= 86_400.0 => {
                Ok(Some((d / CONTROL_PERIOD_S).round() as u64))
            }
            Some(d) => Err(OptionsError::Duration(d)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        driver: DriverArgs,
        #[command(flatten)]
        trial: TrialArgs,
    }

    #[test]
    fn flags_become_validated_options() {
        let cli = Cli::parse_from([
            "x",
            "--clock",
            "realtime",
            "--prefix",
            "p_",
            "--max-torque-nm",
            "0.1,0.2,0.3",
            "--duration-s",
            "2",
        ]);
        let o = cli.driver.options().unwrap();
        assert_eq!(o.clock, ClockMode::Realtime);
        assert_eq!(o.prefix, "p_");
        assert_eq!(o.watchdog_ns, 5_000_000);
        assert_eq!(o.limits.slave_nm, [0.1, 0.2, 0.3]);
        assert_eq!(cli.trial.last_cycle().unwrap(), Some(2000));
        for bad in ["0", "x", "0.1,0.2", "-1", "inf"] {
            let flag = format!("--max-torque-nm={bad}");
            let cli = Cli::parse_from(["x", flag.as_str()]);
            assert!(cli.driver.options().is_err(), "{bad}");
        }
        assert_eq!(o.phase_lead_ns, DEFAULT_PHASE_LEAD_NS);
        assert_eq!(
            o.realtime.fifo_priority,
            Some(shared::settings::HARDWARE_PRIORITY)
        );
        // The hardware's settings come from the system configuration's [hardware] section.
        let dir = std::env::temp_dir().join(format!("driver-options-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let with = |text: &str| {
            let path = dir.join("c.toml");
            std::fs::write(&path, text).unwrap();
            let flag = format!("--config={}", path.display());
            Cli::parse_from(["x", flag.as_str()]).driver.options()
        };
        let o =
            with("[hardware]\nwatchdog_ms = 2.5\nphase_lead_us = 350.0\npriority = 60\ncpu = 1\n")
                .unwrap();
        assert_eq!(o.watchdog_ns, 2_500_000);
        assert_eq!(o.phase_lead_ns, 350_000);
        assert_eq!(o.realtime.fifo_priority, Some(60));
        assert_eq!(o.realtime.cpu, Some(1));
        assert_eq!(
            with("[hardware]\nphase_lead_us = 0.0\n")
                .unwrap()
                .phase_lead_ns,
            0
        );
        for (bad, key) in [
            ("[hardware]\nwatchdog_ms = 0.0\n", "hardware.watchdog_ms"),
            (
                "[hardware]\nphase_lead_us = 801.0\n",
                "hardware.phase_lead_us",
            ),
            ("[hardware]\nwatchdog = 1.0\n", "watchdog"),
        ] {
            let e = with(bad).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains("c.toml"), "{bad}: {e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
