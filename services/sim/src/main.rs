//! `bilateral-sim`: the simulated hardware as a process — the [`Simulator`] handed to the
//! driver kit, which speaks the hardware contract (see `driver_kit`): lockstep (publish the
//! sample of cycle k, wait for the command answering it, integrate 1 ms, repeat) or realtime
//! (the same, woken by the controller's command event, with the hardware watchdog).

use anyhow::{Context, Result};
use clap::Parser;
use dataset::{DatasetWriter, TraceRecord};
use driver_kit::DriverArgs;
use shared::task::{Condition, Task};
use sim::io::SimDevice;
use sim::{SimConfig, Simulator};
use std::path::PathBuf;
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
    #[command(flatten)]
    driver: DriverArgs,
}

fn main() -> ExitCode {
    shared::process::init_logging();
    match run() {
        Ok(code) => code,
        Err(e) => {
            tracing::error!("sim: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run() -> Result<ExitCode> {
    let args = Args::parse();
    shared::process::install_termination_handler().context("installing signal handlers")?;
    let options = args.driver.options()?;
    let condition = Condition::parse(args.task, &args.condition)?;
    let mut config = SimConfig::new(condition, args.seed);
    config.duration_s = args.duration_s;
    if args.no_operator {
        config = config.without_operator();
    }
    let sim = Simulator::new(config).context("building the simulated world")?;
    let trace = match &args.out {
        Some(dir) => Some(DatasetWriter::<TraceRecord>::create(dir.join("trace.npy"))?),
        None => None,
    };
    let mut device = SimDevice::new(sim);
    driver_kit::run(&mut device, &options)?;
    if let Some(mut trace) = trace {
        for m in device.sim.marks() {
            trace.append(m)?;
        }
        let n = trace.finish()?;
        tracing::info!("sim: {} cycles, {n} marks", device.sim.cycle());
    }
    Ok(ExitCode::SUCCESS)
}
