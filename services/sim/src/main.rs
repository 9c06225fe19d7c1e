//! `bilateral-sim`: the simulated hardware as a process — the [`Simulator`] handed to the
//! driver kit, which speaks the hardware contract (see `driver_kit`): lockstep (publish the
//! sample of cycle k, wait for the command answering it, integrate 1 ms, repeat) or realtime
//! (the same, woken by the controller's command event, with the hardware watchdog).

use anyhow::{bail, Context, Result};
use clap::Parser;
use dataset::{DatasetWriter, Durability, TraceRecord};
use driver_kit::{DriverArgs, RunEnd, Session};
use shared::clock::ClockMode;
use shared::msg::ProcessKind;
use shared::task::{Condition, Task};
use shared::trials::TrialPorts;
use sim::io::SimDevice;
use sim::{SimConfig, Simulator};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Two simulated Touch arms, the table and the operator.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// drawing, erasing or writing.
    #[arg(long)]
    task: Task,
    /// key=value[,key=value] (see `bilateral teleop --help`).
    #[arg(long, default_value = "")]
    condition: String,
    /// Seed of the plant variation and the operator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Trial length, s (default: the task's demonstration length).
    #[arg(long)]
    duration_s: Option<f64>,
    /// Nobody at the master (autonomous runs).
    #[arg(long)]
    no_operator: bool,
    /// Write DIR/trace.npy (the marks on the paper) at the end.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Lockstep sets: run trial after trial as the supervisor announces them on
    /// bilateral/set/trial (a fresh world and person from each trial's condition and seed, its
    /// trace.npy in the trial's folder), until SIGTERM.
    #[arg(long)]
    serve_trials: bool,
    #[command(flatten)]
    driver: DriverArgs,
}

fn main() -> ExitCode {
    shared::process::init_logging();
    match run() {
        Ok(code) => code,
        Err(e) => {
            tracing::error!("sim: {e:#}");
            ExitCode::from(shared::process::failure_exit_code(e.as_ref()))
        }
    }
}

fn run() -> Result<ExitCode> {
    let args = Args::parse();
    shared::process::install_termination_handler().context("installing signal handlers")?;
    let options = args.driver.options()?;
    let world = |condition: &str, seed: u64, duration_s: Option<f64>| -> Result<Simulator> {
        let condition = Condition::parse(args.task, condition)?;
        let mut config = SimConfig::new(condition, seed);
        config.duration_s = duration_s;
        if args.no_operator {
            config = config.without_operator();
        }
        Simulator::new(config).context("building the simulated world")
    };
    let mut device = SimDevice::new(world(&args.condition, args.seed, args.duration_s)?);
    if args.serve_trials {
        if options.clock != ClockMode::Lockstep {
            bail!("--serve-trials serves lockstep sets only: a realtime trial starts with fresh processes");
        }
        let session = Session::open(&mut device, &options)?;
        let trials = TrialPorts::open(session.node(), ProcessKind::Hardware)
            .context("opening the trial boundary")?;
        shared::process::notify_ready();
        while let Some(trial) = trials.next() {
            device.sim = world(trial.condition(), trial.seed, Some(trial.duration_s))?;
            tracing::info!(
                "sim: trial {} of the set: {}, seed {}, {} s, watchdog {} ms",
                trial.sequence,
                trial.condition(),
                trial.seed,
                trial.duration_s,
                options.watchdog_ns as f64 / 1e6
            );
            let summary = session.run(&mut device, &options)?;
            if summary.end != RunEnd::Finished {
                return Ok(ExitCode::SUCCESS);
            }
            write_trace(&device.sim, &trial.folder())?;
            report_world_refusals(&device);
            trials.done(&trial);
        }
        session.close(&mut device, 0)?;
        return Ok(ExitCode::SUCCESS);
    }
    // Created before the run, so an unwritable folder is refused before READY.
    let trace = match &args.out {
        Some(dir) => Some(DatasetWriter::<TraceRecord>::create(dir.join("trace.npy"))?),
        None => None,
    };
    driver_kit::run(&mut device, &options)?;
    report_world_refusals(&device);
    if let Some(trace) = trace {
        finish_trace(&device.sim, trace)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Writes `dir/trace.npy` of a set's trial: every mark the trial left on the paper, made
/// durable by the supervisor while it analyses the trial (dataset::Durability).
fn write_trace(sim: &Simulator, dir: &Path) -> Result<()> {
    finish_trace(
        sim,
        DatasetWriter::<TraceRecord>::create(dir.join("trace.npy"))?
            .durability(Durability::Committer),
    )
}

fn finish_trace(sim: &Simulator, mut trace: DatasetWriter<TraceRecord>) -> Result<()> {
    for m in sim.marks() {
        trace.append(m)?;
    }
    let n = trace.finish()?;
    tracing::info!("sim: {} cycles, {n} marks", sim.cycle());
    Ok(())
}

/// Says how many world batches iceoryx2 refused or delivered to nobody (the recorder then
/// finds the gap).
fn report_world_refusals(device: &SimDevice) {
    let unheard = device.world_batches_unheard();
    if unheard > 0 {
        tracing::warn!(
            "sim: {unheard} world batches reached no subscriber (iceoryx2 has no connection to the recorder)"
        );
    }
    let refused = device.world_sends_refused();
    if refused > 0 {
        tracing::warn!(
            "sim: iceoryx2 refused {refused} world batches (of up to {} samples) since the process started",
            shared::msg::WORLD_BATCH
        );
    }
}
