//! The driver kit: everything a hardware process of the bilateral system needs except the
//! device I/O itself.
//!
//! A driver implements [`Device`] (read the encoders, write the torques, enable, disable) and
//! hands it to [`run`] with validated [`DriverOptions`]. The kit then owns the contract of
//! docs/architecture.md "The hardware boundary":
//!
//! - the iceoryx2 ports under the run's prefix (`bilateral/hw/sensor` out,
//!   `bilateral/hw/command` and its ready event in, `bilateral/events` out);
//! - the cycle counter (0, 1, 2… without gaps) and the timestamp of each sample
//!   (CLOCK_MONOTONIC right after the encoder read in realtime, simulated time in lockstep);
//! - the torque limits: every command is clamped per joint (and a non-finite one replaced by
//!   zero) **before** the device sees it, and the next sample says so
//!   ([`FLAG_TORQUE_SATURATED`](shared::msg::SensorSample::FLAG_TORQUE_SATURATED));
//! - the hardware-side watchdog: no command for `watchdog_ms` → zero torque at once, then on
//!   the kit's own 1 ms clock, `FLAG_WATCHDOG_TRIPPED` in every sample meanwhile, one `Fault`
//!   event with [`FaultFlags::HARDWARE_WATCHDOG`](shared::msg::FaultFlags::HARDWARE_WATCHDOG);
//! - start-up (realtime set-up, ports, `enable`, `READY`) and shut-down (SIGTERM → zero
//!   torque → `disable` → exit 0; `FLAG_LAST` on the last sample of a bounded run);
//! - the realtime phase lead: the encoders are read `phase_lead_us` (200 µs) before the
//!   controller's next tick, known from the tick each command carries, and the command is
//!   then caught by a bounded spin before the kit sleeps on its event;
//! - both clocks, and the systemd watchdog ping.
//!
//! Modules: [`device`] (the trait and its value types), [`options`] (validated options and
//! the command-line flags every driver shares), [`limits`] (the clamp, pure), [`ports`]
//! (the only iceoryx2 file), [`run`](mod@run) (the loop).

pub mod device;
pub mod limits;
pub mod options;
pub mod ports;
pub mod run;

pub use device::{Applied, Device, DeviceError, Encoders, Torques};
pub use limits::TorqueLimits;
pub use options::{DriverArgs, DriverOptions, OptionsError, TrialArgs, DEFAULT_PHASE_LEAD_NS};
pub use run::{run, RunEnd, RunError, RunSummary, Session};
