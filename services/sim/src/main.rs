//! `bilateral-sim`: the simulated hardware as a process, speaking the hardware contract.
//!
//! Lockstep: publish the sample of cycle k, wait for the command answering it, integrate 1 ms,
//! repeat. Realtime: the same, woken by the controller's command event; if no command comes
//! within the watchdog time the sim applies zero torque on its own 1 ms clock (what a real
//! driver must do) until commands return.

use anyhow::{bail, Context, Result};
use clap::Parser;
use shared::clock::ClockMode;
use shared::dataset::{DatasetWriter, TraceRecord};
use shared::ipc;
use shared::msg::{ControlEvent, EventKind, FaultFlags, MotorCommand, ProcessKind, SensorSample};
use shared::params::CONTROL_PERIOD_NS;
use shared::process::termination_requested;
use shared::task::{Condition, Task};
use shared::time::{monotonic_ns, sleep_until_ns, Backoff};
use sim::io::Ports;
use sim::{SimConfig, Simulator};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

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
    /// realtime or lockstep.
    #[arg(long, default_value = "lockstep")]
    clock: ClockMode,
    /// Trial length, s (default: the task's demonstration length).
    #[arg(long)]
    duration_s: Option<f64>,
    /// Nobody at the master (autonomous runs).
    #[arg(long)]
    no_operator: bool,
    /// Write DIR/trace.npy (the marks on the paper) at the end.
    #[arg(long)]
    out: Option<PathBuf>,
    /// iceoryx2 prefix of this run (default: $BILATERAL_IOX_PREFIX or "bilateral_").
    #[arg(long)]
    prefix: Option<String>,
    /// Realtime: zero torque if no command arrives for this long, ms.
    #[arg(long, default_value_t = 5.0)]
    watchdog_ms: f64,
    /// Realtime: SCHED_FIFO priority (below the controller's).
    #[arg(long)]
    priority: Option<i32>,
    /// Realtime: CPU core to pin to.
    #[arg(long)]
    cpu: Option<usize>,
    /// Lockstep: give up if no command arrives for this long, s.
    #[arg(long, default_value_t = 2.0)]
    lockstep_timeout_s: f64,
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

fn event(ports: &Ports, kind: EventKind, cycle: u64, code: u32) {
    let e = ControlEvent::now(kind, ProcessKind::Hardware, cycle, code, 0.0);
    ipc::send(&ports.events, e);
}

fn run() -> Result<ExitCode> {
    let args = Args::parse();
    shared::process::install_termination_handler().context("installing signal handlers")?;
    let condition = Condition::parse(args.task, &args.condition)?;
    let mut config = SimConfig::new(condition, args.seed);
    config.duration_s = args.duration_s;
    if args.no_operator {
        config = config.without_operator();
    }
    let mut sim = Simulator::new(config).context("building the simulated world")?;
    let trace = match &args.out {
        Some(dir) => Some(DatasetWriter::<TraceRecord>::create(dir.join("trace.npy"))?),
        None => None,
    };
    let prefix = args.prefix.unwrap_or_else(ipc::prefix_from_env);
    if args.clock == ClockMode::Realtime {
        let report = shared::realtime::apply(&shared::realtime::RealtimeRequest {
            fifo_priority: args.priority,
            cpu: args.cpu,
            lock_memory: true,
        });
        for missing in report.missing() {
            tracing::warn!("realtime guarantee missing: {missing}");
        }
    }
    let ports = Ports::open(&prefix, args.clock).context("opening the hardware ports")?;
    shared::process::notify_ready();

    let watchdog_ns = (args.watchdog_ms * 1e6) as u64;
    let lockstep_timeout = Duration::from_secs_f64(args.lockstep_timeout_s);
    let mut tripped = false;
    let mut next_own_tick = 0u64;
    let mut watchdog_trips = 0u64;
    loop {
        shared::process::watchdog_ping();
        let mut sample = sim.sensor();
        if tripped {
            sample.flags |= SensorSample::FLAG_WATCHDOG_TRIPPED;
        }
        if args.clock == ClockMode::Realtime {
            // A real driver stamps the moment the encoders were read; every latency
            // downstream (controller, inference deadline) is measured from it. Lockstep keeps
            // the simulated time so runs stay bit-for-bit reproducible.
            sample.timestamp_ns = monotonic_ns();
        }
        ipc::send(&ports.sensor, sample);
        ipc::send(&ports.world, sim.world());
        let published = monotonic_ns();
        let expected = sample.cycle;
        let command = match args.clock {
            ClockMode::Lockstep => Backoff::wait_for(lockstep_timeout, || {
                if termination_requested() {
                    return Some(None);
                }
                ipc::receive(&ports.command)
                    .filter(|c| c.cycle >= expected)
                    .map(Some)
            }),
            ClockMode::Realtime => {
                let deadline = if tripped {
                    next_own_tick
                } else {
                    published + watchdog_ns
                };
                let mut got = ports.newest_command().filter(|c| c.cycle >= expected);
                while got.is_none() && !termination_requested() {
                    shared::process::watchdog_ping();
                    let now = monotonic_ns();
                    if now >= deadline {
                        break;
                    }
                    let _ = ports
                        .command_ready
                        .timed_wait(|_| {}, Duration::from_nanos(deadline - now));
                    got = ports.newest_command().filter(|c| c.cycle >= expected);
                }
                if termination_requested() {
                    Some(None)
                } else {
                    Some(got)
                }
            }
        };
        let command = match command {
            Some(Some(c)) => {
                if tripped {
                    tracing::info!("sim: commands resumed at cycle {expected}");
                }
                tripped = false;
                c
            }
            Some(None) if termination_requested() => {
                tracing::info!("sim: terminated at cycle {expected}");
                break;
            }
            Some(None) => {
                // Realtime watchdog: the controller is silent. Zero torque, own 1 ms clock.
                if !tripped {
                    watchdog_trips += 1;
                    tracing::warn!(
                        "sim: no command for {:.1} ms at cycle {expected}: applying zero torque",
                        args.watchdog_ms
                    );
                    event(
                        &ports,
                        EventKind::Fault,
                        expected,
                        FaultFlags::HARDWARE_WATCHDOG,
                    );
                    next_own_tick = monotonic_ns();
                }
                tripped = true;
                next_own_tick += CONTROL_PERIOD_NS;
                sleep_until_ns(next_own_tick);
                MotorCommand {
                    cycle: expected,
                    ..Default::default()
                }
            }
            None => bail!(
                "no command answered cycle {expected} for {:.1} s: controller lost",
                lockstep_timeout.as_secs_f64()
            ),
        };
        sim.step(&command);
        if sample.flags & SensorSample::FLAG_LAST != 0 {
            break;
        }
    }
    if let Some(mut trace) = trace {
        for m in sim.marks() {
            trace.append(m)?;
        }
        let n = trace.finish()?;
        tracing::info!(
            "sim: {} cycles, {n} marks, {watchdog_trips} watchdog trips",
            sim.cycle()
        );
    }
    Ok(ExitCode::SUCCESS)
}
