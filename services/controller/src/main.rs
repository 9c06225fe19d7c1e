//! `bilateral-controller`: the 1 kHz controller as a process.

use anyhow::{bail, Context, Result};
use clap::Parser;
use controller::core::{AutonomousConfig, ControllerConfig};
use controller::io::Ports;
use controller::rt::{self, LoopEnd, LoopOptions, MissPolicy};
use shared::clock::ClockMode;
use shared::config::SystemConfig;
use shared::control::PerturbationConfig;
use shared::msg::ProcessKind;
use shared::realtime::LockstepSide;
use shared::realtime::{self, RealtimeRequest};
use shared::trials::TrialPorts;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The 4ch bilateral controller (1 ms loop).
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// realtime: wake every 1 ms on CLOCK_MONOTONIC; lockstep: step on each sensor sample.
    #[arg(long, default_value = "lockstep")]
    clock: ClockMode,
    /// Lockstep: the core to keep to (the hardware process keeps to another). Default: the
    /// `[controller] cpu` setting, else the first core this process may use.
    #[arg(long)]
    lockstep_cpu: Option<usize>,
    /// iceoryx2 prefix of this run (default: $BILATERAL_IOX_PREFIX or "bilateral_").
    #[arg(long)]
    prefix: Option<String>,
    /// Write timing-controller.json here at the end.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The system configuration (TOML, `shared::config`): the controller reads its
    /// `[controller]` section (priority, CPU, miss policy, command age). Default: the built-in
    /// defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Autonomous mode: the slave follows the inference process's model commands.
    #[arg(long)]
    autonomous: bool,
    /// Autonomous mode: ramp between model commands over one model period instead of holding
    /// each one (smoother torque, one more period of delay).
    #[arg(long)]
    interpolate: bool,
    /// Lockstep sets: serve trial after trial as the supervisor announces them on
    /// bilateral/set/trial (each with fresh filters, observers and safe-stop latch, and its
    /// timing file in the trial's folder), until SIGTERM.
    #[arg(long)]
    serve_trials: bool,
    /// Seed of the trial (per-trial processes; a served set takes each trial's from its
    /// announcement): draws the teleoperation perturbation, if one is configured.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Seconds to wait for the hardware's first sample.
    #[arg(long, default_value_t = 10.0)]
    first_sample_timeout_s: f64,
    /// Test-only: busy-wait this many µs inside every N-th cycle (see --inject-every).
    #[arg(long, default_value_t = 0, hide = true)]
    inject_delay_us: u64,
    /// Test-only: period of the injected delay, cycles.
    #[arg(long, default_value_t = 0, hide = true)]
    inject_every: u64,
}

fn main() -> std::process::ExitCode {
    shared::process::init_logging();
    match run() {
        Ok(code) => code,
        Err(e) => {
            tracing::error!("controller: {e:#}");
            std::process::ExitCode::from(shared::process::failure_exit_code(e.as_ref()))
        }
    }
}

fn run() -> Result<std::process::ExitCode> {
    let args = Args::parse();
    shared::process::install_termination_handler().context("installing signal handlers")?;
    let settings = SystemConfig::load_or_default(args.config.as_deref())?.controller;
    let described = format!(
        "settings from {}: miss policy {} after {} consecutive misses, a model command older than {} cycles latches safe stop",
        SystemConfig::source(args.config.as_deref()),
        settings.miss_policy,
        settings.miss_run_limit,
        settings.max_command_age_cycles
    );
    tracing::info!("controller: {described}");
    let prefix = args.prefix.unwrap_or_else(shared::ipc::prefix_from_env);
    if args.clock == ClockMode::Realtime {
        let report = realtime::apply(&RealtimeRequest {
            fifo_priority: Some(settings.priority),
            cpu: settings.cpu,
            lock_memory: true,
        });
        report.warn_missing();
        if let Err(missing) = realtime::hold_cpu_latency(0) {
            tracing::warn!("realtime guarantee missing: {missing}");
        }
    } else {
        match realtime::pin_lockstep(LockstepSide::Controller, args.lockstep_cpu.or(settings.cpu)) {
            Ok(Some(cpu)) => tracing::debug!("controller: lockstep on core {cpu}"),
            Ok(None) => {}
            Err(e) => tracing::warn!("controller: lockstep handoffs may slow down: {e}"),
        }
    }
    let ports = Ports::open(&prefix, args.clock, args.autonomous)
        .context("opening the controller's ports")?;
    let config = ControllerConfig {
        autonomous: args.autonomous.then_some(AutonomousConfig {
            interpolate: args.interpolate,
            max_command_age_cycles: settings.max_command_age_cycles,
            ..AutonomousConfig::default()
        }),
        perturbation: (settings.teleop_slave_perturbation_nm > 0.0 && !args.autonomous).then_some(
            PerturbationConfig {
                rms_nm: settings.teleop_slave_perturbation_nm,
                correlation_time_s: settings.teleop_slave_perturbation_time_s,
                seed: args.seed,
            },
        ),
        ..ControllerConfig::default()
    };
    if let Some(p) = &config.perturbation {
        tracing::info!(
            "controller: teleoperation with a random torque on the slave's reference, {} N·m rms per joint, correlation time {} s",
            p.rms_nm,
            p.correlation_time_s
        );
    }
    let opts = LoopOptions {
        clock: args.clock,
        first_sample_timeout: Duration::from_secs_f64(args.first_sample_timeout_s),
        lockstep_hardware_timeout: Duration::from_secs(2),
        realtime_hardware_lost_cycles: 200,
        inject_delay: Duration::from_micros(args.inject_delay_us),
        inject_every: args.inject_every,
        lockstep_inference_timeout: Duration::from_secs(5),
        miss_policy: MissPolicy {
            action: settings.miss_policy,
            run_limit: settings.miss_run_limit,
        },
    };
    if args.serve_trials {
        if args.clock != ClockMode::Lockstep {
            bail!("--serve-trials serves lockstep sets only: a realtime trial starts with fresh processes");
        }
        let trials = TrialPorts::open(&ports.node, ProcessKind::Controller)
            .context("opening the trial boundary")?;
        shared::process::notify_ready();
        while let Some(trial) = trials.next() {
            // Each trial's slice of the log says what it ran with.
            tracing::info!(
                "controller: trial {} of the set, {described}",
                trial.sequence
            );
            // The model's answer to the last state of the previous trial was never taken.
            let _ = ports.newest_model_command();
            let config = ControllerConfig {
                perturbation: config.perturbation.map(|p| PerturbationConfig {
                    seed: trial.seed,
                    ..p
                }),
                ..config
            };
            let report = rt::run(&ports, config, opts);
            let end = report.end;
            let code = finish(report, Some(&trial.folder()), args.clock)?;
            if code != 0 || end != LoopEnd::Finished {
                return Ok(std::process::ExitCode::from(code));
            }
            trials.done(&trial);
        }
        return Ok(std::process::ExitCode::SUCCESS);
    }
    shared::process::notify_ready();
    let report = rt::run(&ports, config, opts);
    let code = finish(report, args.out.as_deref(), args.clock)?;
    Ok(std::process::ExitCode::from(code))
}

/// Logs what a run (or one trial of a set) did, writes its timing file to `out`, and returns
/// the exit status it calls for.
fn finish(report: rt::LoopReport, out: Option<&Path>, clock: ClockMode) -> Result<u8> {
    let summary = report
        .stats
        .summary("controller", &clock.to_string(), 1000.0);
    tracing::info!(
        "controller: {:?} after {} cycles ({} stale), {} deadline misses, wake-up p99 {:.1} µs, compute p99 {:.1} µs",
        report.end,
        summary.cycles,
        report.stale,
        summary.deadline_misses,
        summary.wake_latency.p99_us,
        summary.compute.p99_us
    );
    if report.refused != Default::default() {
        tracing::warn!(
            "controller: iceoryx2 refused {} sends and {} notifications",
            report.refused.sends,
            report.refused.notifies
        );
    }
    if let Some((cycle, cause)) = report.safe_stop {
        tracing::warn!(
            "controller: safe stop since cycle {cycle} (fault bits {:#x}: {cause})",
            cause.bits()
        );
    }
    if let Some(dir) = out {
        let path = dir.join("timing-controller.json");
        let json = serde_json::to_string_pretty(&summary)?;
        std::fs::write(&path, json).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(match report.end {
        LoopEnd::Finished | LoopEnd::Terminated => 0,
        LoopEnd::NoHardware => {
            tracing::error!(
                "controller: no sensor sample arrived: is the hardware process running?"
            );
            3
        }
        LoopEnd::HardwareLost => {
            tracing::error!("controller: sensor samples stopped: hardware lost");
            4
        }
    })
}
