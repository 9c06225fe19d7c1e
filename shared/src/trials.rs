//! Serving a set of trials through one set of processes (lockstep): the ports each process
//! opens for the trial boundary, and the supervisor's side of it. A trial boundary is a
//! [`TrialStart`] on `bilateral/set/trial`; each process answers it with a [`TrialEnd`] on
//! `bilateral/set/trial-end` once everything the trial produced in it is written. A process
//! that cannot finish a trial exits non-zero instead: the supervisor fails that trial with the
//! process's own last words and starts a fresh set of processes for the next one.

use crate::ipc::{self, Delivery, Ipc, IpcError, Notify, Pub, Sub, Topic, Wake};
use crate::msg::{ProcessKind, TrialEnd, TrialStart};
use crate::process::{termination_requested, watchdog_ping};
use crate::topics;
use iceoryx2::prelude::Node;
use std::time::Duration;

impl Topic for TrialStart {
    const NAME: &'static str = topics::TRIAL;
    const BUFFER: usize = 4;
    const SAFE_OVERFLOW: bool = false;
}

impl Topic for TrialEnd {
    const NAME: &'static str = topics::TRIAL_END;
    const BUFFER: usize = 16;
    const SAFE_OVERFLOW: bool = false;
    // One per process of the set, and a probe.
    const PUBLISHERS: usize = 6;
}

/// Between trials a process sleeps on the announcement event this long at most, then looks
/// again (a signal ends the sleep at once; the systemd watchdog is pinged on each look).
const IDLE_WAIT: Duration = Duration::from_millis(50);

/// A process's side of the trial boundary.
pub struct TrialPorts {
    start: Sub<TrialStart>,
    end: Pub<TrialEnd>,
    /// Wakes this process when a trial is announced.
    ready: Wake,
    /// Wakes the supervisor once this process has answered.
    end_ready: Notify,
    source: ProcessKind,
}

impl TrialPorts {
    /// Opens both topics and their events on `node` for the process `source`.
    pub fn open(node: &Node<Ipc>, source: ProcessKind) -> Result<Self, IpcError> {
        Ok(Self {
            start: TrialStart::subscriber(node)?,
            end: TrialEnd::publisher(node, Delivery::Lossless)?,
            ready: Wake::open(node, topics::TRIAL_READY)?,
            end_ready: ipc::notifier(node, topics::TRIAL_END_READY)?,
            source,
        })
    }

    /// Waits for the next trial; `None` when SIGINT/SIGTERM arrives first (the set is over).
    /// It sleeps on the announcement event rather than polling: between two trials the
    /// supervisor judges, plots and reports the last one, and a set's three or four idle
    /// processes polling every few hundred microseconds would take turns on the cores that
    /// work needs (one wake-up per trial instead).
    pub fn next(&self) -> Option<TrialStart> {
        loop {
            watchdog_ping();
            if termination_requested() {
                return None;
            }
            if let Some(t) = ipc::receive(&self.start) {
                return Some(t);
            }
            self.ready.wait(IDLE_WAIT);
        }
    }

    /// Says that everything `trial` produced in this process is written. `false` if iceoryx2
    /// refused (the supervisor then times the trial out and names this process).
    pub fn done(&self, trial: &TrialStart) -> bool {
        let sent = ipc::send(
            &self.end,
            TrialEnd {
                sequence: trial.sequence,
                source: self.source as u32,
                reserved: 0,
            },
        );
        // A lost notification only delays the supervisor to its next look.
        let _ = self.end_ready.notify();
        sent
    }
}

/// The supervisor's side of the trial boundary.
pub struct TrialAnnouncer {
    start: Pub<TrialStart>,
    end: Sub<TrialEnd>,
    ready: Notify,
    end_ready: Wake,
}

impl TrialAnnouncer {
    /// Opens both topics and their events on the supervisor's `node`.
    pub fn open(node: &Node<Ipc>) -> Result<Self, IpcError> {
        Ok(Self {
            start: TrialStart::publisher(node, Delivery::Lossless)?,
            end: TrialEnd::subscriber(node)?,
            ready: ipc::notifier(node, topics::TRIAL_READY)?,
            end_ready: Wake::open(node, topics::TRIAL_END_READY)?,
        })
    }

    /// Announces `trial` to every process; `false` if iceoryx2 refused.
    pub fn announce(&self, trial: &TrialStart) -> bool {
        let sent = ipc::send(&self.start, *trial);
        // A lost notification only delays each process to its next look.
        let _ = self.ready.notify();
        sent
    }

    /// The next answer waiting, if any.
    pub fn answer(&self) -> Option<TrialEnd> {
        ipc::receive(&self.end)
    }

    /// Sleeps until a process answers or `timeout` passes (or a signal arrives).
    pub fn wait_answer(&self, timeout: Duration) {
        self.end_ready.wait(timeout);
    }
}
