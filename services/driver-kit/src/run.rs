//! The hardware loop: `(realtime: sleep to the phase lead) → read → stamp → publish → wait for
//! the command → clamp → write`, in either clock mode, with the watchdog, the limits and the
//! start-up and shut-down handshake.
//!
//! After start-up nothing here allocates (beyond iceoryx2's one handle per published sample,
//! see `tests/no_alloc.rs`) except the log lines of a watchdog trip and of its recovery,
//! which are state changes, not the steady path.

use crate::device::{Device, DeviceError, Torques};
use crate::options::{DriverOptions, COMMAND_SPIN_EARLY_NS, COMMAND_SPIN_MARGIN_NS};
use crate::ports::Ports;
use shared::clock::ClockMode;
use shared::ipc::{wait_next, IpcError, Next, RefusalCounts};
use shared::msg::{EventKind, FaultFlags, MotorCommand, SensorSample};
use shared::params::CONTROL_PERIOD_NS;
use shared::process::{termination_requested, watchdog_ping};
use shared::time::{monotonic_ns, sleep_until_ns, spin_until};
use std::time::Duration;

/// How a run ended without error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// The last sample of a bounded run (`FLAG_LAST`) was answered.
    Finished,
    /// SIGINT/SIGTERM: zero torque was written and the device disabled.
    Terminated,
}

/// What a run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunSummary {
    /// Why it ended.
    pub end: RunEnd,
    /// Samples published (cycles 0..cycles).
    pub cycles: u64,
    /// Times the watchdog tripped (commands stopped for the watchdog time).
    pub watchdog_trips: u64,
    /// Cycles zero torque was applied by the watchdog.
    pub watchdog_cycles: u64,
    /// Commands the limits clamped (or zeroed for a non-finite torque).
    pub clamped: u64,
    /// What iceoryx2 refused: samples and events never sent.
    pub refused: RefusalCounts,
}

/// Why a run failed. The device was sent zero torque and disabled (best effort) first.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The ports could not be created.
    #[error("opening the hardware ports: {0}")]
    Ports(#[from] IpcError),
    /// A device call failed.
    #[error("{op} failed at cycle {cycle}: {source}")]
    Device {
        /// "enable", "read_encoders", "write_torques" or "disable".
        op: &'static str,
        /// Cycle of the failure.
        cycle: u64,
        /// What the device said.
        source: DeviceError,
    },
    /// Lockstep: no command answered a sample within the timeout.
    #[error("no command answered cycle {cycle} for {timeout_s:.1} s: controller lost")]
    ControllerLost {
        /// The unanswered cycle.
        cycle: u64,
        /// The timeout, s.
        timeout_s: f64,
    },
}

/// What the wait for a command produced.
enum Answer {
    Command(MotorCommand),
    /// Realtime: the watchdog time passed without a command.
    Silent,
    Terminated,
    /// Lockstep: the timeout passed.
    Lost,
}

/// Runs `device` under `opts` until the last sample of a bounded run was answered, a
/// signal, or an error. Sets up realtime scheduling (realtime clock), opens the ports,
/// enables the device, prints READY, then loops; disables the device on every way out.
pub fn run<D: Device>(device: &mut D, opts: &DriverOptions) -> Result<RunSummary, RunError> {
    let session = Session::open(device, opts)?;
    shared::process::notify_ready();
    let result = session.run(device, opts);
    let closed = session.close(device, result.as_ref().map_or(0, |s| s.cycles));
    let summary = result?;
    closed?;
    Ok(summary)
}

/// The hardware contract set up once — scheduling, ports, the device enabled — for one run or,
/// in a lockstep set, for run after run ([`run`](Self::run) from cycle 0 each time, with the
/// device's world reset by the caller in between).
pub struct Session {
    ports: Ports,
}

impl Session {
    /// Sets up realtime scheduling (realtime clock), opens the ports and the device's own,
    /// and enables the device. The caller prints READY when its own ports are open too.
    pub fn open<D: Device>(device: &mut D, opts: &DriverOptions) -> Result<Self, RunError> {
        let name = device.name();
        if let Err(e) = shared::process::install_termination_handler() {
            tracing::warn!("{name}: cannot install the signal handlers: {e}");
        }
        if opts.clock == ClockMode::Realtime {
            let report = shared::realtime::apply(&opts.realtime);
            report.warn_missing();
        } else {
            use shared::realtime::{pin_lockstep, LockstepSide};
            match pin_lockstep(
                LockstepSide::Hardware,
                opts.lockstep_cpu.or(opts.realtime.cpu),
            ) {
                Ok(Some(cpu)) => tracing::debug!("{name}: lockstep on core {cpu}"),
                Ok(None) => {}
                Err(e) => tracing::warn!("{name}: lockstep handoffs may slow down: {e}"),
            }
        }
        let ports = Ports::open(&opts.prefix, opts.clock)?;
        device.open_ports(&ports.node, opts.clock)?;
        device.enable().map_err(|source| RunError::Device {
            op: "enable",
            cycle: 0,
            source,
        })?;
        Ok(Self { ports })
    }

    /// The node the ports live on (a process opens its extra ports on it).
    pub fn node(&self) -> &iceoryx2::prelude::Node<shared::ipc::Ipc> {
        &self.ports.node
    }

    /// One run from cycle 0: until the last sample was answered, a signal, or an error (then
    /// zero torque is written before returning).
    pub fn run<D: Device>(
        &self,
        device: &mut D,
        opts: &DriverOptions,
    ) -> Result<RunSummary, RunError> {
        let name = device.name();
        // A command left from an earlier run of the session must not answer this one's cycle 0.
        while self.ports.next_command().is_some() {}
        let mut summary = RunSummary {
            end: RunEnd::Finished,
            cycles: 0,
            watchdog_trips: 0,
            watchdog_cycles: 0,
            clamped: 0,
            refused: RefusalCounts::default(),
        };
        let result = cycles(device, opts, &self.ports, &mut summary);
        device.run_ended();
        summary.refused = self.ports.refused.counts();
        if !matches!(result, Ok(RunEnd::Finished)) {
            // SIGTERM or a failure: zero torque first.
            let _ = device.write_torques(&Torques::ZERO);
        }
        summary.end = result?;
        tracing::info!(
            "{name}: {} cycles, {} watchdog trips ({} cycles at zero torque), {} commands clamped, {} sends refused",
            summary.cycles,
            summary.watchdog_trips,
            summary.watchdog_cycles,
            summary.clamped,
            summary.refused.sends
        );
        Ok(summary)
    }

    /// Disables the device (`cycle`: where the last run ended, for the error).
    pub fn close<D: Device>(self, device: &mut D, cycle: u64) -> Result<(), RunError> {
        device.disable().map_err(|source| RunError::Device {
            op: "disable",
            cycle,
            source,
        })
    }
}

/// The loop proper.
fn cycles<D: Device>(
    device: &mut D,
    opts: &DriverOptions,
    ports: &Ports,
    summary: &mut RunSummary,
) -> Result<RunEnd, RunError> {
    let name = device.name();
    let watchdog_ms = opts.watchdog_ns as f64 / 1e6;
    let mut tripped = false;
    let mut saturated = false;
    let mut next_own_tick = 0u64;
    // Realtime with a phase lead: when to read, `lead` before the controller's next tick.
    let mut next_read_ns: Option<u64> = None;
    let mut cycle = 0u64;
    loop {
        watchdog_ping();
        // Phased: the controller tick this sample is for.
        let tick_ns = next_read_ns.take().map(|t| {
            sleep_until_ns(t);
            t + opts.phase_lead_ns
        });
        let encoders = device.read_encoders().map_err(|source| RunError::Device {
            op: "read_encoders",
            cycle,
            source,
        })?;
        // A real driver stamps the moment the encoders were read; every latency downstream
        // (controller, inference deadline) is measured from it. Lockstep keeps the simulated
        // time so runs stay bit-for-bit reproducible.
        let timestamp_ns = match opts.clock {
            ClockMode::Realtime => monotonic_ns(),
            ClockMode::Lockstep => cycle * CONTROL_PERIOD_NS,
        };
        if !encoders
            .master_rad
            .iter()
            .chain(encoders.slave_rad.iter())
            .all(|v| v.is_finite())
        {
            return Err(RunError::Device {
                op: "read_encoders",
                cycle,
                source: DeviceError::NonFinite,
            });
        }
        let last = device.is_finished() || opts.last_cycle.is_some_and(|l| cycle >= l);
        let mut flags = 0;
        if tripped {
            flags |= SensorSample::FLAG_WATCHDOG_TRIPPED;
        }
        if saturated {
            flags |= SensorSample::FLAG_TORQUE_SATURATED;
        }
        if last {
            flags |= SensorSample::FLAG_LAST;
        }
        let sample = SensorSample {
            cycle,
            timestamp_ns,
            master_theta_rad: encoders.master_rad,
            slave_theta_rad: encoders.slave_rad,
            flags,
            reserved: 0,
        };
        ports.send_sensor(sample);
        device.published(&sample);
        summary.cycles = cycle + 1;
        let published = monotonic_ns();
        let answer = match opts.clock {
            ClockMode::Lockstep => wait_lockstep(ports, cycle, opts.lockstep_timeout),
            ClockMode::Realtime => {
                let deadline = if tripped {
                    next_own_tick
                } else {
                    published + opts.watchdog_ns
                };
                // Phased, the command is due just after the tick: spinning for it then spares
                // a wake-up (tens of µs here, with millisecond tails).
                let spin = tick_ns.map(|t| {
                    (
                        t.saturating_sub(COMMAND_SPIN_EARLY_NS),
                        t + COMMAND_SPIN_MARGIN_NS,
                    )
                });
                wait_realtime(ports, cycle, spin, deadline)
            }
        };
        let torques = match answer {
            Answer::Command(c) => {
                if tripped {
                    tracing::info!("{name}: commands resumed at cycle {cycle}");
                }
                tripped = false;
                if opts.clock == ClockMode::Realtime && opts.phase_lead_ns > 0 {
                    next_read_ns = c
                        .controller_tick_ns(monotonic_ns())
                        .map(|tick| tick + CONTROL_PERIOD_NS - opts.phase_lead_ns);
                }
                let (t, clamped) = opts.limits.apply(&c.master_torque_nm, &c.slave_torque_nm);
                summary.clamped += u64::from(clamped);
                saturated = clamped;
                t
            }
            Answer::Terminated => {
                tracing::info!("{name}: terminated at cycle {cycle}");
                return Ok(RunEnd::Terminated);
            }
            Answer::Lost => {
                return Err(RunError::ControllerLost {
                    cycle,
                    timeout_s: opts.lockstep_timeout.as_secs_f64(),
                })
            }
            Answer::Silent => {
                // The controller is silent: zero torque now, then on our own 1 ms clock.
                let now = monotonic_ns();
                if !tripped {
                    summary.watchdog_trips += 1;
                    tracing::warn!(
                        "{name}: no command for {watchdog_ms:.1} ms at cycle {cycle}: applying zero torque"
                    );
                    ports.event(
                        EventKind::Fault,
                        cycle,
                        FaultFlags::HARDWARE_WATCHDOG.bits(),
                    );
                    next_own_tick = now;
                }
                tripped = true;
                summary.watchdog_cycles += 1;
                next_own_tick = if now > next_own_tick + CONTROL_PERIOD_NS {
                    now + CONTROL_PERIOD_NS // descheduled: no burst of catch-up cycles
                } else {
                    next_own_tick + CONTROL_PERIOD_NS
                };
                saturated = false;
                Torques::ZERO
            }
        };
        let applied = device
            .write_torques(&torques)
            .map_err(|source| RunError::Device {
                op: "write_torques",
                cycle,
                source,
            })?;
        saturated |= applied.saturated;
        cycle += 1;
        if last {
            return Ok(RunEnd::Finished);
        }
    }
}

/// Lockstep: the command answering `expected`, polled with the bounded busy-wait.
#[inline]
fn wait_lockstep(ports: &Ports, expected: u64, timeout: Duration) -> Answer {
    match wait_next(timeout, || {
        ports.next_command().filter(|c| c.cycle >= expected)
    }) {
        Next::Message(c) => Answer::Command(c),
        Next::Terminated => Answer::Terminated,
        Next::TimedOut => Answer::Lost,
    }
}

/// Realtime: the newest command answering `expected`, woken by the command event until
/// `deadline_ns` (CLOCK_MONOTONIC); with `spin = (from, until)`, polled instead from `from` to
/// `until`, the window in which a phased command is due.
#[inline]
fn wait_realtime(
    ports: &Ports,
    expected: u64,
    spin: Option<(u64, u64)>,
    deadline_ns: u64,
) -> Answer {
    let newest = || ports.newest_command().filter(|c| c.cycle >= expected);
    let mut got = None;
    if let Some((from, until)) = spin {
        got = sleep_on_event(ports, &newest, from.min(deadline_ns)).or_else(|| {
            spin_until(until.min(deadline_ns), || {
                let c = newest();
                (c.is_some() || termination_requested()).then_some(c)
            })
            .flatten()
        });
    }
    if got.is_none() {
        got = sleep_on_event(ports, &newest, deadline_ns);
    }
    match got {
        _ if termination_requested() => Answer::Terminated,
        Some(c) => Answer::Command(c),
        None => Answer::Silent,
    }
}

/// The command `newest` finds, woken by the command event, until `until_ns` or a signal.
#[inline]
fn sleep_on_event(
    ports: &Ports,
    newest: &impl Fn() -> Option<MotorCommand>,
    until_ns: u64,
) -> Option<MotorCommand> {
    let mut got = newest();
    while got.is_none() && !termination_requested() {
        watchdog_ping();
        let now = monotonic_ns();
        if now >= until_ns {
            break;
        }
        ports.wait_command_ready(Duration::from_nanos(until_ns - now));
        got = newest();
    }
    got
}
