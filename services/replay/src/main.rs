//! `bilateral-replay`: a driver that plays back a recorded trial's encoder angles
//! (`samples.npy`: θm, θs per cycle) as the hardware, one sample per command (lockstep) or
//! per 1 ms (realtime), so a controller can be re-run on recorded data offline. Torques move
//! nothing; each one is compared with the motor torque recorded for that cycle and the
//! largest difference is reported at the end (0 when the same controller re-runs the same
//! data). With `--out DIR` it leaves the recorded trial's trace.npy there (or an empty one),
//! so the trial's summary can be made. Everything else is the driver kit.

use anyhow::{ensure, Context, Result};
use clap::Parser;
use dataset::{read_npy, DatasetWriter, SampleRecord, TraceRecord};
use driver_kit::{Applied, Device, DeviceError, DriverArgs, Encoders, Torques, TrialArgs};
use std::path::PathBuf;
use std::process::ExitCode;

/// Plays a recorded dataset's encoder angles as the hardware.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// The recorded samples.npy.
    #[arg(long)]
    samples: PathBuf,
    #[command(flatten)]
    driver: DriverArgs,
    #[command(flatten)]
    trial: TrialArgs,
}

/// The recording, the row being played and how far the torques strayed from it.
struct Replay {
    rows: Vec<SampleRecord>,
    /// Index of the row last read (None before the first read).
    current: Option<usize>,
    /// Largest |τ − recorded motor torque| so far, N·m.
    max_torque_diff_nm: f64,
    commands: u64,
}

impl Device for Replay {
    fn name(&self) -> &'static str {
        "replay"
    }

    fn read_encoders(&mut self) -> Result<Encoders, DeviceError> {
        let next = self.current.map_or(0, |c| c + 1);
        let row = self.rows.get(next).ok_or(DeviceError::Exhausted)?;
        self.current = Some(next);
        Ok(Encoders {
            master_rad: row.theta_m(),
            slave_rad: row.theta_s(),
        })
    }

    fn is_finished(&self) -> bool {
        self.current.is_some_and(|c| c + 1 >= self.rows.len())
    }

    fn write_torques(&mut self, t: &Torques) -> Result<Applied, DeviceError> {
        if let Some(row) = self.current.and_then(|c| self.rows.get(c)) {
            let m = [row.motor_m1, row.motor_m2, row.motor_m3];
            let s = row.motor_s();
            let recorded = m.iter().chain(s.iter());
            for (a, b) in t.master_nm.iter().chain(t.slave_nm.iter()).zip(recorded) {
                self.max_torque_diff_nm = self.max_torque_diff_nm.max((a - b).abs());
            }
            self.commands += 1;
        }
        Ok(Applied::default())
    }
}

fn main() -> ExitCode {
    shared::process::init_logging();
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("replay: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run() -> Result<()> {
    let args = Args::parse();
    let mut options = args.driver.options()?;
    options.last_cycle = args.trial.last_cycle()?;
    let rows: Vec<SampleRecord> =
        read_npy(&args.samples).with_context(|| format!("reading {}", args.samples.display()))?;
    ensure!(
        !rows.is_empty(),
        "{} holds no samples",
        args.samples.display()
    );
    for (k, r) in rows.iter().enumerate() {
        ensure!(
            r.cycle == k as u64,
            "row {k} is cycle {}: not a gap-free recording",
            r.cycle
        );
    }
    if let Some(out) = &args.trial.out {
        // The trial's summary reads trace.npy: the recorded trial's marks, or none.
        let recorded = args.samples.with_file_name("trace.npy");
        if std::fs::copy(&recorded, out.join("trace.npy")).is_err() {
            DatasetWriter::<TraceRecord>::create(out.join("trace.npy"))?.finish()?;
        }
    }
    let mut replay = Replay {
        rows,
        current: None,
        max_torque_diff_nm: 0.0,
        commands: 0,
    };
    driver_kit::run(&mut replay, &options)?;
    tracing::info!(
        "replay: {} of {} rows played, {} commands, max |τ − recorded motor torque| {:.3e} N·m",
        replay.current.map_or(0, |c| c + 1),
        replay.rows.len(),
        replay.commands,
        replay.max_torque_diff_nm
    );
    Ok(())
}
