//! The 20 ms loop: `wait → newest state → step → publish`, in either clock mode.
//!
//! Lockstep: every state whose cycle is a multiple of the model period is answered, and the
//! controller waits for the answer, so a run is reproducible. Realtime: the loop wakes every
//! 20 ms on its own clock and answers the newest state; its deadline runs from that state's
//! sensor timestamp to the command's publication.
//!
//! After a failed step the policy is latched off: it publishes one invalid command (the
//! controller holds the slave), reports the fault, and only drains states until it is stopped.

use crate::io::Ports;
use crate::policy::{Policy, StepModel};
use crate::session::StepError;
use shared::clock::ClockMode;
use shared::ipc::{wait_next, wait_next_yielding, Next, RefusalCounts};
use shared::msg::{BilateralState, ControlEvent, EventKind, ModelCommand, ModelFault, ProcessKind};
use shared::process::{termination_requested, watchdog_ping};
use shared::time::{monotonic_ns, sleep_until_ns};
use shared::timing::CycleStats;
use std::time::Duration;

/// How the loop runs.
#[derive(Debug, Clone, Copy)]
pub struct LoopOptions {
    /// Clock mode.
    pub clock: ClockMode,
    /// Model period in control cycles (20).
    pub period_cycles: u64,
    /// How long to wait for the controller's first state.
    pub first_state_timeout: Duration,
    /// How long without a state before the controller counts as lost.
    pub state_timeout: Duration,
    /// Lockstep sets: the trial's last state cycle; the loop ends after it (`Finished`).
    pub last_cycle: Option<u64>,
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    /// SIGINT/SIGTERM (the normal end: the supervisor stops inference first).
    Terminated,
    /// Lockstep sets: the trial's last state was seen.
    Finished,
    /// No state ever arrived.
    NoController,
    /// States stopped arriving.
    ControllerLost,
}

/// What the loop reports when it ends.
#[derive(Debug)]
pub struct LoopReport {
    /// Why it ended.
    pub end: LoopEnd,
    /// Step timing (realtime: wake-up latency and compute, misses against the 20 ms deadline).
    pub stats: CycleStats,
    /// Steps run.
    pub steps: u64,
    /// Realtime wake-ups that found no new state.
    pub no_new_state: u64,
    /// The step that failed, if one did: (state cycle, why).
    pub fault: Option<(u64, StepError)>,
    /// What iceoryx2 refused: commands and events never sent.
    pub refused: RefusalCounts,
}

fn fault_code(e: &StepError) -> ModelFault {
    match e {
        StepError::NonFinite { .. } | StepError::NonFiniteInput { .. } => ModelFault::NonFinite,
        StepError::OutOfRange { .. } => ModelFault::OutOfRange,
        StepError::Runtime(_) => ModelFault::Runtime,
    }
}

/// Steps the policy on `state` and publishes the command (or the invalid report).
fn answer<M: StepModel>(
    ports: &Ports,
    policy: &mut Policy<M>,
    state: &BilateralState,
    report: &mut LoopReport,
) {
    let step = policy.steps();
    let mut message = ModelCommand {
        cycle: state.cycle,
        state_timestamp_ns: state.sensor_timestamp_ns,
        step,
        ..Default::default()
    };
    match policy.step(&state.slave) {
        Ok(command) => message.command = command,
        Err(e) => {
            let code = fault_code(&e);
            message.flags = ModelCommand::FLAG_INVALID;
            message.fault = code as u32;
            let event = ControlEvent::now(
                EventKind::Fault,
                ProcessKind::Inference,
                state.cycle,
                code as u32,
                step as f64,
            );
            ports.refused.send(&ports.events, event);
            report.fault = Some((state.cycle, e));
        }
    }
    message.published_ns = monotonic_ns();
    ports.refused.send(&ports.command, message);
    report.steps += 1;
}

/// Runs until stopped, the controller is lost, or (lockstep) its states stop.
pub fn run<M: StepModel>(ports: &Ports, policy: &mut Policy<M>, opts: LoopOptions) -> LoopReport {
    let mut report = LoopReport {
        end: LoopEnd::NoController,
        stats: CycleStats::new(),
        steps: 0,
        no_new_state: 0,
        fault: None,
        refused: RefusalCounts::default(),
    };
    let first = match wait_next(opts.first_state_timeout, || ports.next_state()) {
        Next::Message(s) => s,
        Next::Terminated => {
            report.end = LoopEnd::Terminated;
            return report;
        }
        Next::TimedOut => return report,
    };
    match opts.clock {
        ClockMode::Lockstep => lockstep(ports, policy, first, &opts, &mut report),
        ClockMode::Realtime => realtime(ports, policy, first, &opts, &mut report),
    }
    report.refused = ports.refused.counts();
    if report.refused != RefusalCounts::default() {
        tracing::warn!("inference: iceoryx2 refused {} sends", report.refused.sends);
    }
    report
}

fn lockstep<M: StepModel>(
    ports: &Ports,
    policy: &mut Policy<M>,
    first: BilateralState,
    opts: &LoopOptions,
    report: &mut LoopReport,
) {
    let mut state = first;
    loop {
        if report.fault.is_none() && state.cycle.is_multiple_of(opts.period_cycles) {
            let t0 = monotonic_ns();
            answer(ports, policy, &state, report);
            report.stats.record_compute(monotonic_ns() - t0);
        }
        if opts.last_cycle.is_some_and(|last| state.cycle >= last) {
            report.end = LoopEnd::Finished;
            return;
        }
        // The controller shares this core in lockstep: never hold it while waiting.
        match wait_next_yielding(opts.state_timeout, || ports.next_state()) {
            Next::Message(next) => state = next,
            Next::Terminated => {
                report.end = LoopEnd::Terminated;
                return;
            }
            Next::TimedOut => {
                report.end = LoopEnd::ControllerLost;
                return;
            }
        }
    }
}

fn realtime<M: StepModel>(
    ports: &Ports,
    policy: &mut Policy<M>,
    first: BilateralState,
    opts: &LoopOptions,
    report: &mut LoopReport,
) {
    let period_ns = opts.period_cycles * shared::params::CONTROL_PERIOD_NS;
    let lost_after = (opts.state_timeout.as_nanos() as u64 / period_ns).max(1);
    let mut pending = Some(first);
    let mut last_cycle = None;
    let mut without_state = 0u64;
    let mut due = monotonic_ns();
    let mut tick = 0u64;
    loop {
        let woke = monotonic_ns();
        watchdog_ping();
        if termination_requested() {
            report.end = LoopEnd::Terminated;
            return;
        }
        let newest = pending.take().or_else(|| ports.newest_state());
        match newest {
            Some(state) if Some(state.cycle) != last_cycle => {
                without_state = 0;
                last_cycle = Some(state.cycle);
                if report.fault.is_none() {
                    answer(ports, policy, &state, report);
                    let done = monotonic_ns();
                    let deadline = state.sensor_timestamp_ns + period_ns;
                    report.stats.record(tick, due, woke, done, deadline);
                    if done > deadline {
                        let e = ControlEvent::now(
                            EventKind::DeadlineMiss,
                            ProcessKind::Inference,
                            state.cycle,
                            0,
                            (done - deadline) as f64,
                        );
                        ports.refused.send(&ports.events, e);
                    }
                }
            }
            _ => {
                report.no_new_state += 1;
                without_state += 1;
                if without_state > lost_after {
                    report.end = LoopEnd::ControllerLost;
                    return;
                }
            }
        }
        tick += 1;
        due += period_ns;
        let now = monotonic_ns();
        if now > due + period_ns {
            // Whole model periods overrun (a stall): each is a step that never ran, a missed
            // 20 ms deadline, counted and reported; resume on the next period boundary.
            let skipped = (now - due) / period_ns;
            let lateness = now - due;
            report
                .stats
                .record_stall(last_cycle.unwrap_or(0), due, lateness, skipped);
            let e = ControlEvent::now(
                EventKind::DeadlineMiss,
                ProcessKind::Inference,
                last_cycle.unwrap_or(0),
                0,
                lateness as f64,
            );
            ports.refused.send(&ports.events, e);
            due += skipped * period_ns;
            tick += skipped;
        }
        sleep_until_ns(due);
    }
}
