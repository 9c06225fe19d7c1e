//! `bilateral-inference`: an ONNX LSTM policy as a process, stepping every 20 ms.

use anyhow::{bail, Context, Result};
use clap::Parser;
use inference::contract::ContractError;
use inference::io::Ports;
use inference::policy::Policy;
use inference::rt::{self, LoopEnd, LoopOptions};
use inference::session::{self, ModelSession, SessionOptions};
use shared::clock::ClockMode;
use shared::config::SystemConfig;
use shared::msg::ProcessKind;
use shared::realtime::{self, RealtimeRequest};
use shared::trials::TrialPorts;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Runs a trained policy (ONNX, with the contract of onnx/CONTRACT.md) against the controller.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The model file.
    #[arg(long)]
    model: PathBuf,
    /// realtime: step every 20 ms on CLOCK_MONOTONIC; lockstep: answer every 20th state.
    #[arg(long, default_value = "lockstep")]
    clock: ClockMode,
    /// Lockstep: the core to keep to, the controller's (they take turns on it). Default: the
    /// `[inference] cpu` setting, else the first core this process may use.
    #[arg(long)]
    lockstep_cpu: Option<usize>,
    /// Refuse a model trained on another task.
    #[arg(long)]
    task: Option<String>,
    /// Refuse a model of another kind (s2s, s2m, sm2sm).
    #[arg(long)]
    kind: Option<String>,
    /// Load and check the model (its contract, its graph, and its ranges against the robot),
    /// print the whole contract, and exit.
    #[arg(long)]
    check: bool,
    /// iceoryx2 prefix of this run (default: $BILATERAL_IOX_PREFIX or "bilateral_").
    #[arg(long)]
    prefix: Option<String>,
    /// Write timing-inference.json here at the end.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The ONNX Runtime shared library (default: $ORT_DYLIB_PATH, else the one `bash
    /// onnx/setup.sh` installs in .venv).
    #[arg(long)]
    ort_library: Option<PathBuf>,
    /// The system configuration (TOML, `shared::config`): inference reads its `[inference]`
    /// section (intra-op threads, range margin, priority, CPU). Default: the built-in defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Let ONNX Runtime's threads spin between steps.
    #[arg(long)]
    spinning: bool,
    /// Lockstep sets: serve trial after trial as the supervisor announces them on
    /// bilateral/set/trial (the LSTM state reset and primed for each, its timing file in the
    /// trial's folder), until SIGTERM; the model is loaded and warmed up once.
    #[arg(long)]
    serve_trials: bool,
    /// Seconds to wait for the controller's first state.
    #[arg(long, default_value_t = 30.0)]
    first_state_timeout_s: f64,
}

fn main() -> ExitCode {
    shared::process::init_logging();
    match run() {
        Ok(code) => code,
        Err(e) => {
            tracing::error!("inference: {e:#}");
            ExitCode::from(shared::process::failure_exit_code(e.as_ref()))
        }
    }
}

fn run() -> Result<ExitCode> {
    let args = Args::parse();
    let settings = SystemConfig::load_or_default(args.config.as_deref())?.inference;
    let described = format!(
        "settings from {}: {} intra-op threads, range margin {}",
        SystemConfig::source(args.config.as_deref()),
        settings.intra_threads,
        settings.range_margin
    );
    tracing::info!("inference: {described}");
    shared::process::install_termination_handler().context("installing signal handlers")?;
    let library = session::find_library(args.ort_library.as_deref()).context(
        "the ONNX Runtime library was not found: run `bash onnx/setup.sh`, or set ORT_DYLIB_PATH / --ort-library",
    )?;
    let env = session::environment(&library)?;
    let options = SessionOptions {
        intra_threads: settings.intra_threads,
        spinning: args.spinning,
        range_margin: settings.range_margin,
    };
    let mut model = ModelSession::load(&env, &args.model, options)?;
    let contract = model.contract().clone();
    if let Some(task) = &args.task {
        if &contract.task != task {
            return Err(ContractError::Mismatch {
                path: args.model.clone(),
                field: "bilateral.task",
                found: contract.task.clone(),
                expected: task.clone(),
            }
            .into());
        }
    }
    if let Some(kind) = &args.kind {
        if contract.kind.name() != kind {
            return Err(ContractError::Mismatch {
                path: args.model.clone(),
                field: "bilateral.kind",
                found: contract.kind.to_string(),
                expected: kind.clone(),
            }
            .into());
        }
    }
    contract.check_robot(&shared::params::SafetyLimits::DEFAULT)?;
    if args.check {
        println!("{}: {}", args.model.display(), contract.describe());
        if !contract.conditions.is_empty() {
            // Read by `bilateral` to run such a model only where it was trained.
            println!("conditions: {}", contract.conditions.join(","));
        }
        print!("{}", contract.details());
        return Ok(ExitCode::SUCCESS);
    }
    model
        .warm_up(50)
        .with_context(|| format!("warming up {}", args.model.display()))?;
    if args.clock == ClockMode::Realtime {
        let report = realtime::apply(&RealtimeRequest {
            fifo_priority: Some(settings.priority),
            cpu: settings.cpu,
            lock_memory: true,
        });
        report.warn_missing();
    } else {
        match realtime::pin_lockstep(
            realtime::LockstepSide::Inference,
            args.lockstep_cpu.or(settings.cpu),
        ) {
            Ok(Some(cpu)) => tracing::debug!("inference: lockstep on core {cpu}"),
            Ok(None) => {}
            Err(e) => tracing::warn!("inference: lockstep handoffs may slow down: {e}"),
        }
    }
    let prefix = args
        .prefix
        .clone()
        .unwrap_or_else(shared::ipc::prefix_from_env);
    let ports = Ports::open(&prefix, args.clock).context("opening the inference ports")?;
    tracing::info!("inference: {}", contract.describe());
    let mut policy = Policy::new(model);
    let opts = LoopOptions {
        clock: args.clock,
        period_cycles: (contract.step_period_s * 1000.0).round() as u64,
        first_state_timeout: Duration::from_secs_f64(args.first_state_timeout_s),
        state_timeout: Duration::from_secs(match args.clock {
            ClockMode::Lockstep => 10,
            ClockMode::Realtime => 1,
        }),
        last_cycle: None,
    };
    if args.serve_trials {
        if args.clock != ClockMode::Lockstep {
            bail!("--serve-trials serves lockstep sets only: a realtime trial starts with fresh processes");
        }
        let trials = TrialPorts::open(&ports.node, ProcessKind::Inference)
            .context("opening the trial boundary")?;
        shared::process::notify_ready();
        while let Some(trial) = trials.next() {
            // Each trial's slice of the log says what it ran with.
            tracing::info!(
                "inference: trial {} of the set, {described}",
                trial.sequence
            );
            policy.reset();
            let opts = LoopOptions {
                last_cycle: Some(trial.cycles.saturating_sub(1)),
                ..opts
            };
            let report = rt::run(&ports, &mut policy, opts);
            let end = report.end;
            let code = finish(report, Some(&trial.folder()), &args)?;
            if code != 0 || end != LoopEnd::Finished {
                return Ok(ExitCode::from(code));
            }
            trials.done(&trial);
        }
        return Ok(ExitCode::SUCCESS);
    }
    shared::process::notify_ready();
    let report = rt::run(&ports, &mut policy, opts);
    let code = finish(report, args.out.as_deref(), &args)?;
    Ok(ExitCode::from(code))
}

/// Logs what a run (or one trial of a set) did, writes its timing file to `out`, and returns
/// the exit status it calls for, or the refused step as the error.
fn finish(report: rt::LoopReport, out: Option<&Path>, args: &Args) -> Result<u8> {
    let summary = report
        .stats
        .summary("inference", &args.clock.to_string(), 20_000.0);
    tracing::info!(
        "inference: {:?} after {} steps, {} deadline misses, compute p99 {:.1} µs",
        report.end,
        report.steps,
        summary.deadline_misses,
        summary.compute.p99_us
    );
    if let Some(dir) = out {
        let path = dir.join("timing-inference.json");
        std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some((cycle, e)) = &report.fault {
        bail!(
            "{}: step at cycle {cycle} refused: {e}; the controller was told and holds the slave",
            args.model.display()
        );
    }
    Ok(match report.end {
        LoopEnd::Terminated | LoopEnd::Finished => 0,
        LoopEnd::NoController => {
            tracing::error!("inference: no state arrived: is the controller running?");
            3
        }
        LoopEnd::ControllerLost => {
            tracing::error!("inference: the controller's states stopped: controller lost");
            4
        }
    })
}
