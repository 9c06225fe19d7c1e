//! `bilateral-touch`: a skeleton driver for two 3D Systems Touch devices (master, slave) on
//! the vendor's OpenHaptics HD API, on top of the driver kit.
//!
//! **Not built against the real library here** (OpenHaptics cannot be installed on CI):
//! `--features openhaptics` links `libHD` on a lab PC; `--features stub` links the crate's
//! own no-op HD symbols so the whole path compiles, links and starts; without either the
//! binary only says how to build it. Before the first power-on, follow the checklist in
//! docs/hardware.md and pass `bilateral conformance --driver` on it.

#[cfg(all(feature = "openhaptics", feature = "stub"))]
compile_error!("features `openhaptics` and `stub` are exclusive");

#[cfg(any(feature = "openhaptics", feature = "stub"))]
mod device;
mod hd;
#[cfg(feature = "stub")]
mod stub;

use std::process::ExitCode;

/// Two Touch devices as the bilateral system's hardware.
#[derive(Debug, clap::Parser)]
#[command(version, about)]
struct Args {
    /// The master's device name (Touch Setup).
    #[arg(long, default_value = "Master")]
    master: String,
    /// The slave's device name (Touch Setup).
    #[arg(long, default_value = "Slave")]
    slave: String,
    #[command(flatten)]
    driver: driver_kit::DriverArgs,
    #[command(flatten)]
    trial: driver_kit::TrialArgs,
}

fn main() -> ExitCode {
    shared::process::init_logging();
    match run() {
        Ok(code) => code,
        Err(e) => {
            tracing::error!("touch: {e:#}");
            ExitCode::from(1)
        }
    }
}

#[cfg(any(feature = "openhaptics", feature = "stub"))]
fn run() -> anyhow::Result<ExitCode> {
    use clap::Parser;
    let args = Args::parse();
    let mut options = args.driver.options()?;
    options.last_cycle = args.trial.last_cycle()?;
    let calibration = device::Calibration::default();
    let mut pair = device::TouchPair::new(&args.master, &args.slave, calibration)?;
    driver_kit::run(&mut pair, &options)?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(any(feature = "openhaptics", feature = "stub")))]
fn run() -> anyhow::Result<ExitCode> {
    use clap::Parser;
    let _ = Args::parse();
    let _ = hd::HD_FORCE_OUTPUT;
    tracing::error!(
        "bilateral-touch was built without a device backend: rebuild with `--features openhaptics` on a PC with OpenHaptics (libHD), or `--features stub` to try it without a device"
    );
    Ok(ExitCode::from(2))
}
