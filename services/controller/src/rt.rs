//! The 1 ms loop: `wait → read newest → step → send → record`, in either clock mode.
//! After start-up nothing here allocates, locks or logs synchronously; events go out as
//! iceoryx2 messages and the timing summary is written after the loop.

use crate::core::{BilateralController, ControllerConfig, StepOutput};
use crate::io::Ports;
use shared::clock::ClockMode;
use shared::ipc;
use shared::ipc::{wait_next, Next, RefusalCounts};
use shared::msg::{ControlEvent, EventKind, FaultFlags, MotorCommand, ProcessKind, SensorSample};
use shared::params::CONTROL_PERIOD_NS;
use shared::process::{termination_requested, watchdog_ping};
use shared::time::{monotonic_ns, sleep_until_ns};
use shared::timing::CycleStats;
use shared::topics;
use std::time::Duration;

pub use crate::miss::{MissAction, MissPolicy, DEGRADED_GAIN_SCALE, RECOVERY_CYCLES};
use crate::miss::{MissStep, MissTracker};

/// How the loop runs.
#[derive(Debug, Clone, Copy)]
pub struct LoopOptions {
    /// Clock mode.
    pub clock: ClockMode,
    /// How long to wait for the hardware's first sample.
    pub first_sample_timeout: Duration,
    /// Lockstep: how long without a sample before the hardware counts as lost.
    pub lockstep_hardware_timeout: Duration,
    /// Realtime: consecutive cycles without a sample before the hardware counts as lost
    /// (the controller is already in safe stop long before).
    pub realtime_hardware_lost_cycles: u32,
    /// Test-only fault injection: busy-wait this long inside every `inject_every`-th cycle.
    pub inject_delay: Duration,
    /// Period of the injected delay, cycles (0 = never).
    pub inject_every: u64,
    /// Lockstep, autonomous: how long to wait for the model command of a model cycle before
    /// counting inference as lost (safe stop, and no more waiting).
    pub lockstep_inference_timeout: Duration,
    /// Realtime: what a run of deadline misses does.
    pub miss_policy: MissPolicy,
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    /// The hardware flagged its last sample and the controller answered it.
    Finished,
    /// SIGINT/SIGTERM.
    Terminated,
    /// No first sample arrived.
    NoHardware,
    /// Samples stopped arriving.
    HardwareLost,
}

/// What the loop reports when it ends.
#[derive(Debug, Clone)]
pub struct LoopReport {
    /// Why it ended.
    pub end: LoopEnd,
    /// Cycle timing.
    pub stats: CycleStats,
    /// Cycles stepped on a sample.
    pub stepped: u64,
    /// Cycles without a fresh sample (realtime).
    pub stale: u64,
    /// Safe stop, if entered: (cycle, cause).
    pub safe_stop: Option<(u64, FaultFlags)>,
    /// Model commands taken (autonomous mode).
    pub model_commands: u64,
    /// Times the deadline-miss policy acted (degraded or stopped).
    pub policy_actions: u64,
    /// What iceoryx2 refused: sends and notifications (a refused command or state is a
    /// cycle the hardware or the recorder never saw).
    pub refused: RefusalCounts,
}

fn event(ports: &Ports, kind: EventKind, cycle: u64, code: FaultFlags, value: f64) {
    let e = ControlEvent::now(kind, ProcessKind::Controller, cycle, code.bits(), value);
    ports.refused.send(&ports.events, e);
}

/// Sends the command, wakes the hardware, and (for a cycle with a fresh sample) the state.
/// `tick_ns` (realtime) is the tick the command belongs to, so the hardware can read its
/// encoders just before the next one.
#[inline]
fn publish(ports: &Ports, out: &StepOutput, last: bool, fresh: bool, tick_ns: Option<u64>) {
    let mut command = out.command;
    if last {
        command.flags |= MotorCommand::FLAG_LAST;
    }
    if let Some(t) = tick_ns {
        command.tick_ns_low32 = MotorCommand::tick_low32(t);
    }
    ports.send_command(command);
    // Realtime hardware sleeps on this event; in lockstep it polls (driver_kit's bounded
    // busy-wait), and the notification would be a system call per cycle for nobody.
    if tick_ns.is_some() {
        ports.refused.notify(&ports.command_ready);
    }
    if fresh {
        ports.refused.send(&ports.state, out.state);
    }
    if let Some(cause) = out.entered_safe_stop {
        event(ports, EventKind::SafeStop, out.state.cycle, cause, 0.0);
    }
}

#[inline]
fn inject(opts: &LoopOptions, cycle: u64) {
    if opts.inject_every > 0 && cycle.is_multiple_of(opts.inject_every) && cycle > 0 {
        let until = monotonic_ns() + opts.inject_delay.as_nanos() as u64;
        while monotonic_ns() < until {
            std::hint::spin_loop();
        }
    }
}

/// Runs the loop until the hardware's last sample, a signal, or a lost hardware.
pub fn run(ports: &Ports, config: ControllerConfig, opts: LoopOptions) -> LoopReport {
    let mut report = LoopReport {
        end: LoopEnd::NoHardware,
        stats: CycleStats::new(),
        stepped: 0,
        stale: 0,
        safe_stop: None,
        model_commands: 0,
        policy_actions: 0,
        refused: RefusalCounts::default(),
    };
    let first = match wait_next(opts.first_sample_timeout, || ports.next_sensor()) {
        Next::Message(first) => first,
        Next::Terminated => {
            report.end = LoopEnd::Terminated;
            return report;
        }
        Next::TimedOut => {
            report.end = LoopEnd::NoHardware;
            return report;
        }
    };
    let mut ctrl = BilateralController::new(config, &first);
    match opts.clock {
        ClockMode::Lockstep => lockstep(ports, &mut ctrl, first, &opts, &mut report),
        ClockMode::Realtime => realtime(ports, &mut ctrl, first, &opts, &mut report),
    }
    report.safe_stop = ctrl.safe_stop().map(|s| (s.cycle, s.cause));
    report.refused = ports.refused.counts();
    report
}

fn lockstep(
    ports: &Ports,
    ctrl: &mut BilateralController,
    first: SensorSample,
    opts: &LoopOptions,
    report: &mut LoopReport,
) {
    let mut sample = first;
    let model_period = ctrl.autonomous().map(|a| a.model_period_cycles.max(1));
    let mut inference_alive = true;
    loop {
        let t0 = monotonic_ns();
        inject(opts, sample.cycle);
        let out = ctrl.step(&sample);
        let last = sample.flags & SensorSample::FLAG_LAST != 0;
        publish(ports, &out, last, true, None);
        report.stats.record_compute(monotonic_ns() - t0);
        report.stepped += 1;
        // A system call every 2048 cycles, not every cycle: the recorder sleeps until a batch
        // is waiting instead of taking a core from this loop and the hardware's on its own clock.
        if let Some(ready) = &ports.recorded_ready {
            if last
                || report
                    .stepped
                    .is_multiple_of(topics::RECORDED_NOTIFY_CYCLES)
            {
                ports.refused.notify(ready);
            }
        }
        if last {
            report.end = LoopEnd::Finished;
            return;
        }
        if let Some(period) = model_period {
            if inference_alive && sample.cycle.is_multiple_of(period) {
                // The model answers the state just published; the next cycle uses it, so
                // every run is reproducible regardless of how fast inference is.
                inference_alive = wait_model_command(ports, ctrl, sample.cycle, opts, report);
            }
        }
        match wait_next(opts.lockstep_hardware_timeout, || ports.next_sensor()) {
            Next::Message(next) => sample = next,
            Next::Terminated => {
                report.end = LoopEnd::Terminated;
                return;
            }
            Next::TimedOut => {
                report.end = LoopEnd::HardwareLost;
                return;
            }
        }
    }
}

/// Lockstep: waits for the command predicted from the state of `cycle`. `false` when inference
/// is lost (timeout or an invalid command): the controller is then in safe stop.
fn wait_model_command(
    ports: &Ports,
    ctrl: &mut BilateralController,
    cycle: u64,
    opts: &LoopOptions,
    report: &mut LoopReport,
) -> bool {
    // Inference shares this core in lockstep: give it the core at once.
    let got = ipc::wait_next_yielding(opts.lockstep_inference_timeout, || {
        ipc::receive(ports.model_command.as_ref()?).filter(|c| c.cycle >= cycle)
    });
    match got {
        Next::Message(command) => {
            report.model_commands += 1;
            let entered = ctrl.set_model_command(&command);
            if let Some(cause) = entered {
                event(ports, EventKind::SafeStop, cycle, cause, 0.0);
            }
            command.is_valid()
        }
        Next::Terminated => true,
        Next::TimedOut => {
            if let Some(cause) = ctrl.request_safe_stop(FaultFlags::INFERENCE_STALE) {
                event(ports, EventKind::SafeStop, cycle, cause, 0.0);
            }
            false
        }
    }
}

fn realtime(
    ports: &Ports,
    ctrl: &mut BilateralController,
    first: SensorSample,
    opts: &LoopOptions,
    report: &mut LoopReport,
) {
    let period = CONTROL_PERIOD_NS;
    let mut due = monotonic_ns();
    let mut pending = Some(first);
    let mut tick = 0u64;
    let mut without_sample: u32 = 0;
    let mut misses = MissTracker::new(opts.miss_policy);
    loop {
        let woke = monotonic_ns();
        watchdog_ping();
        if termination_requested() {
            report.end = LoopEnd::Terminated;
            return;
        }
        let sample = pending.take().or_else(|| ports.newest_sensor());
        if let Some(command) = ports.newest_model_command() {
            report.model_commands += 1;
            if let Some(cause) = ctrl.set_model_command(&command) {
                event(ports, EventKind::SafeStop, command.cycle, cause, 0.0);
            }
        }
        inject(opts, tick);
        let fresh = sample.is_some();
        let (out, last) = match sample {
            Some(s) => {
                without_sample = 0;
                report.stepped += 1;
                (ctrl.step(&s), s.flags & SensorSample::FLAG_LAST != 0)
            }
            None => {
                // The hardware has not answered the last command yet (its wake-up was late):
                // repeat the hold, count it, and never invent a state sample.
                without_sample += 1;
                report.stale += 1;
                (ctrl.missed(), false)
            }
        };
        publish(ports, &out, last, fresh, Some(due));
        let done = monotonic_ns();
        let deadline = due + period;
        report.stats.record(tick, due, woke, done, deadline);
        let late = done > deadline;
        if late {
            event(
                ports,
                EventKind::DeadlineMiss,
                tick,
                FaultFlags::NONE,
                (done - deadline) as f64,
            );
        }
        // The periods this cycle overran entirely never ran: each is a missed deadline, for
        // the statistics and for the policy (one long stall must fire it as many late cycles
        // in a row would).
        let next_due = due + period;
        let now = monotonic_ns();
        let skipped = if now > next_due + period {
            (now - next_due) / period
        } else {
            0
        };
        if skipped > 0 {
            report.stats.record_skipped(skipped);
        }
        match misses.observe_stall(late, skipped) {
            MissStep::Hold => {}
            MissStep::Degrade => {
                ctrl.set_gain_scale(DEGRADED_GAIN_SCALE);
                report.policy_actions += 1;
                event(
                    ports,
                    EventKind::Fault,
                    tick,
                    FaultFlags::DEADLINE_POLICY,
                    DEGRADED_GAIN_SCALE,
                );
            }
            MissStep::SafeStop { run } => {
                if let Some(cause) = ctrl.request_safe_stop(FaultFlags::DEADLINE_POLICY) {
                    report.policy_actions += 1;
                    event(ports, EventKind::SafeStop, tick, cause, run as f64);
                }
            }
            MissStep::Recover => {
                ctrl.set_gain_scale(1.0);
                event(
                    ports,
                    EventKind::Fault,
                    tick,
                    FaultFlags::DEADLINE_POLICY,
                    1.0,
                );
            }
        }
        tick += 1 + skipped;
        if last {
            report.end = LoopEnd::Finished;
            return;
        }
        if without_sample > opts.realtime_hardware_lost_cycles {
            report.end = LoopEnd::HardwareLost;
            return;
        }
        // Overran by more than a whole period: resume on the next period boundary instead of
        // running a burst of back-to-back cycles (the skipped periods were counted above).
        due = next_due + skipped * period;
        sleep_until_ns(due);
    }
}
