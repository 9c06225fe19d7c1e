//! What a driver run is configured with: validated [`DriverOptions`], and the command-line
//! flags every driver shares ([`DriverArgs`], plus [`TrialArgs`], the trial flags the
//! supervisor passes to any hardware program).

use crate::limits::TorqueLimits;
use shared::clock::ClockMode;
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

/// The largest phase lead, ns: the read must come after the previous command was written.
pub const MAX_PHASE_LEAD_NS: u64 = 800_000;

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
        }
    }
}

/// A flag value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptionsError {
    /// The watchdog must be in (0, 1000] ms.
    #[error("--watchdog-ms {0} must be in (0, 1000]")]
    Watchdog(f64),
    /// The lockstep timeout must be in (0, 3600] s.
    #[error("--lockstep-timeout-s {0} must be in (0, 3600]")]
    LockstepTimeout(f64),
    /// A torque limit must be finite and in (0, 5] N·m.
    #[error("--max-torque-nm {0:?}: expected one or three comma-separated values in (0, 5] N·m")]
    TorqueLimit(String),
    /// The duration must be in (0, 86400] s.
    #[error("--duration-s {0} must be in (0, 86400]")]
    Duration(f64),
    /// The phase lead must be in [0, 800] µs.
    #[error(
        "--phase-lead-us {0} must be in [0, 800] (0: read right after the torques are written)"
    )]
    PhaseLead(f64),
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
    /// Realtime: zero torque if no command arrives for this long, ms.
    #[arg(long, default_value_t = shared::settings::HARDWARE_WATCHDOG_MS)]
    pub watchdog_ms: f64,
    /// Lockstep: give up if no command arrives for this long, s.
    #[arg(long, default_value_t = 2.0)]
    pub lockstep_timeout_s: f64,
    /// Torque limit, N·m: one value for every joint or three (joints 1,2,3), both robots.
    /// Commands beyond it are clamped before the device sees them.
    #[arg(long, default_value = "0.45")]
    pub max_torque_nm: String,
    /// Realtime: SCHED_FIFO priority (below the controller's).
    #[arg(long)]
    pub priority: Option<i32>,
    /// Realtime: CPU core to pin to.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Realtime: read the encoders this long before the controller's next tick, µs (0: right
    /// after writing the torques; the controller then steps on a sample one period old).
    #[arg(long, default_value_t = DEFAULT_PHASE_LEAD_NS as f64 / 1e3)]
    pub phase_lead_us: f64,
}

impl DriverArgs {
    /// The validated options (the prefix from `--prefix` or the environment).
    pub fn options(&self) -> Result<DriverOptions, OptionsError> {
        if !(self.watchdog_ms > 0.0 && self.watchdog_ms <= 1000.0) {
            return Err(OptionsError::Watchdog(self.watchdog_ms));
        }
        if !(self.lockstep_timeout_s > 0.0 && self.lockstep_timeout_s <= 3600.0) {
            return Err(OptionsError::LockstepTimeout(self.lockstep_timeout_s));
        }
        let lead_ns = self.phase_lead_us * 1e3;
        if !(lead_ns >= 0.0 && lead_ns <= MAX_PHASE_LEAD_NS as f64) {
            return Err(OptionsError::PhaseLead(self.phase_lead_us));
        }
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
            watchdog_ns: (self.watchdog_ms * 1e6) as u64,
            lockstep_timeout: Duration::from_secs_f64(self.lockstep_timeout_s),
            limits: TorqueLimits {
                master_nm: joints,
                slave_nm: joints,
            },
            last_cycle: None,
            realtime: RealtimeRequest {
                fifo_priority: self.priority,
                cpu: self.cpu,
                lock_memory: true,
            },
            phase_lead_ns: lead_ns as u64,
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
        let cli = Cli::parse_from(["x", "--watchdog-ms", "0"]);
        assert!(cli.driver.options().is_err());
        assert_eq!(o.phase_lead_ns, DEFAULT_PHASE_LEAD_NS);
        let lead = |v: &str| {
            let flag = format!("--phase-lead-us={v}");
            Cli::parse_from(["x", flag.as_str()]).driver.options()
        };
        assert_eq!(lead("0").unwrap().phase_lead_ns, 0);
        assert_eq!(lead("350").unwrap().phase_lead_ns, 350_000);
        for bad in ["-1", "801", "NaN"] {
            let e = lead(bad).unwrap_err().to_string();
            assert!(e.contains("--phase-lead-us"), "{bad}: {e}");
        }
    }
}
