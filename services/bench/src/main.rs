//! `bilateral-bench [--quick] [--out DIR]`: the system's latencies beside what a user would
//! otherwise use and beside the machine's own limit, every baseline measured in the same run.
//! Prints a table and writes `bench.json` and one PNG per section into `--out`. Sections: IPC
//! (iceoryx2 against a Unix socket and a pipe, pinned and unpinned), wake-up latency (against
//! cyclictest), inference (ONNX Runtime against tract and a nalgebra LSTM, thread settings),
//! end to end in realtime mode, throughput (lockstep speed, training per epoch).

mod e2e;
mod exchange;
mod infer;
mod lstm;
mod plot;
mod report;
mod sections;
mod stats;
mod throughput;
mod wake;
mod wire;

use clap::Parser;
use std::path::PathBuf;

/// Command line.
#[derive(Debug, Parser)]
#[command(
    name = "bilateral-bench",
    about = "Latency benchmarks beside their baselines"
)]
pub struct Args {
    /// Fewer samples per measurement (about a minute instead of several).
    #[arg(long)]
    quick: bool,
    /// Where bench.json and the PNGs go.
    #[arg(long, default_value = "runs/bench")]
    out: PathBuf,
    /// Directory holding `bilateral` and the services (default: beside this executable, else
    /// the repository's target/release).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Demonstrations for the training-time row (default: runs/drawing, else /work/data/drawing-demo).
    #[arg(long)]
    train_data: Option<PathBuf>,
    /// Only these sections (ipc, wake, inference, e2e, throughput), comma separated.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    #[arg(long, hide = true)]
    echo_server: Option<String>,
    #[arg(long, hide = true, default_value = "")]
    prefix: String,
    #[arg(long, hide = true)]
    dir: Option<PathBuf>,
    #[arg(long, hide = true)]
    cpu: Option<usize>,
    #[arg(long, hide = true)]
    wake_loop: Option<u64>,
    #[arg(long, hide = true)]
    spin: bool,
    #[arg(long, hide = true)]
    dma_zero: bool,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let result = if let Some(kind) = &args.echo_server {
        exchange::Kind::parse(kind).and_then(|k| {
            exchange::serve(
                k,
                args.dir.as_deref().unwrap_or(std::path::Path::new(".")),
                &args.prefix,
                args.cpu,
            )
        })
    } else if let Some(cycles) = args.wake_loop {
        wake::run_loop(cycles, args.cpu.unwrap_or(0), args.dma_zero)
    } else if args.spin {
        wake::spin(args.cpu.unwrap_or(1))
    } else {
        sections::run_all(&args)
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bilateral-bench: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
