//! `bilateral-recorder`: writes one trial's 1 ms samples to `DIR/samples.npy`.

use anyhow::{bail, Context, Result};
use clap::Parser;
use dataset::{DatasetWriter, Durability, SampleRecord};
use recorder::join::Joiner;
use recorder::record::{self, Ports, RecordError, Timeouts};
use shared::clock::ClockMode;
use shared::msg::ProcessKind;
use shared::task::{Condition, Task};
use shared::trials::TrialPorts;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Records every 1 ms sample of a run; exits non-zero if any sample is lost.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Trial folder; the dataset is DIR/samples.npy (required unless --serve-trials).
    #[arg(long, required_unless_present = "serve_trials")]
    out: Option<PathBuf>,
    /// Number of 1 ms cycles to record (required unless --serve-trials).
    #[arg(long, required_unless_present = "serve_trials")]
    cycles: Option<u64>,
    /// Lockstep sets: record trial after trial as the supervisor announces them on
    /// bilateral/set/trial (its folder, cycle count and condition), until SIGTERM.
    #[arg(long)]
    serve_trials: bool,
    /// Task (for the condition columns).
    #[arg(long)]
    task: Task,
    /// Condition, key=value[,key=value].
    #[arg(long, default_value = "")]
    condition: String,
    /// Also record the simulator's ground truth (off for a real driver).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    world: bool,
    /// The controller's clock. lockstep: drain when the controller says a batch waits
    /// (bilateral/controller/recorded-ready); realtime: every 2 ms. Realtime pacing works
    /// with either controller, only slower in lockstep.
    #[arg(long, default_value = "realtime")]
    clock: ClockMode,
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
            let unconnected = e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<RecordError>(),
                    Some(RecordError::Unconnected { .. })
                )
            });
            ExitCode::from(if unconnected {
                shared::process::EXIT_UNCONNECTED
            } else {
                shared::process::failure_exit_code(e.as_ref())
            })
        }
    }
}

fn run() -> Result<ExitCode> {
    let args = Args::parse();
    shared::process::install_termination_handler().context("installing signal handlers")?;
    let prefix = args
        .prefix
        .clone()
        .unwrap_or_else(shared::ipc::prefix_from_env);
    let mut ports =
        Ports::open(&prefix, args.world, args.clock).context("opening the recorder's ports")?;
    let timeouts = Timeouts {
        first: Duration::from_secs_f64(args.first_timeout_s),
        between: Duration::from_secs_f64(args.stall_timeout_s),
    };
    if args.serve_trials {
        let trials = TrialPorts::open(&ports.node, ProcessKind::Recorder)
            .context("opening the trial boundary")?;
        shared::process::notify_ready();
        while let Some(trial) = trials.next() {
            let condition = Condition::parse(args.task, trial.condition())?;
            let path = trial.folder().join("samples.npy");
            // The supervisor syncs a set's trial while it analyses it (dataset::Durability).
            let writer =
                DatasetWriter::<SampleRecord>::create(&path)?.durability(Durability::Committer);
            let code = record_trial(
                &mut ports,
                &args,
                condition,
                writer,
                &path,
                trial.cycles,
                timeouts,
            )?;
            if code != 0 {
                return Ok(ExitCode::from(code));
            }
            trials.done(&trial);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let condition = Condition::parse(args.task, &args.condition)?;
    let (Some(out), Some(cycles)) = (&args.out, args.cycles) else {
        bail!("--out and --cycles are required unless --serve-trials");
    };
    let path = out.join("samples.npy");
    let writer = DatasetWriter::<SampleRecord>::create(&path)?;
    shared::process::notify_ready();
    let code = record_trial(
        &mut ports, &args, condition, writer, &path, cycles, timeouts,
    )?;
    Ok(ExitCode::from(code))
}

/// Records one trial into `writer` (at `path`); the exit status it calls for (0, or 130 when
/// interrupted), or the error that broke the recording.
fn record_trial(
    ports: &mut Ports,
    args: &Args,
    condition: Condition,
    writer: DatasetWriter<SampleRecord>,
    path: &Path,
    cycles: u64,
    timeouts: Timeouts,
) -> Result<u8> {
    let mut joiner = Joiner::new(condition, args.world);
    match record::record(ports, &mut joiner, writer, cycles, timeouts) {
        Ok(n) => {
            tracing::info!("recorder: {n} samples, no gap, in {}", path.display());
            Ok(0)
        }
        Err(RecordError::Interrupted { written, expected }) => {
            tracing::warn!(
                "recorder: interrupted; {} holds the first {written} of {expected} samples",
                path.display()
            );
            Ok(130)
        }
        Err(e) => Err(e.into()),
    }
}
