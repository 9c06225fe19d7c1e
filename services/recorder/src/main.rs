//! `bilateral-recorder`: writes one trial's 1 ms samples to `DIR/samples.npy`.

use anyhow::{Context, Result};
use clap::Parser;
use dataset::{DatasetWriter, SampleRecord};
use recorder::join::Joiner;
use recorder::record::{self, Ports, RecordError, Timeouts};
use shared::task::{Condition, Task};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Records every 1 ms sample of a run; exits non-zero if any sample is lost.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Trial folder; the dataset is DIR/samples.npy.
    #[arg(long)]
    out: PathBuf,
    /// Number of 1 ms cycles to record.
    #[arg(long)]
    cycles: u64,
    /// Task (for the condition columns).
    #[arg(long)]
    task: Task,
    /// Condition, key=value[,key=value].
    #[arg(long, default_value = "")]
    condition: String,
    /// Also record the simulator's ground truth (off for a real driver).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    world: bool,
    /// iceoryx2 prefix of this run (default: $BILATERAL_IOX_PREFIX or "bilateral_").
    #[arg(long)]
    prefix: Option<String>,
    /// Seconds to wait for the first sample.
    #[arg(long, default_value_t = 30.0)]
    first_timeout_s: f64,
    /// Seconds without a sample before the recording fails.
    #[arg(long, default_value_t = 3.0)]
    stall_timeout_s: f64,
}

fn main() -> ExitCode {
    shared::process::init_logging();
    match run() {
        Ok(code) => code,
        Err(e) => {
            tracing::error!("recorder: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run() -> Result<ExitCode> {
    let args = Args::parse();
    shared::process::install_termination_handler().context("installing signal handlers")?;
    let condition = Condition::parse(args.task, &args.condition)?;
    let prefix = args.prefix.unwrap_or_else(shared::ipc::prefix_from_env);
    let path = args.out.join("samples.npy");
    let writer = DatasetWriter::<SampleRecord>::create(&path)?;
    let ports = Ports::open(&prefix, args.world).context("opening the recorder's ports")?;
    shared::process::notify_ready();
    let mut joiner = Joiner::new(condition, args.world);
    let timeouts = Timeouts {
        first: Duration::from_secs_f64(args.first_timeout_s),
        between: Duration::from_secs_f64(args.stall_timeout_s),
    };
    match record::record(&ports, &mut joiner, writer, args.cycles, timeouts) {
        Ok(n) => {
            tracing::info!("recorder: {n} samples, no gap, in {}", path.display());
            Ok(ExitCode::SUCCESS)
        }
        Err(RecordError::Interrupted { written, expected }) => {
            tracing::warn!(
                "recorder: interrupted; {} holds the first {written} of {expected} samples",
                path.display()
            );
            Ok(ExitCode::from(130))
        }
        Err(e) => Err(e.into()),
    }
}
