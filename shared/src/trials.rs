//! Serving a set of trials through one set of processes (lockstep): the ports each process
//! opens for the trial boundary, and the supervisor's side of it. A trial boundary is a
//! [`TrialStart`] on `bilateral/set/trial`; each process answers it with a [`TrialEnd`] on
//! `bilateral/set/trial-end` once everything the trial produced in it is written. A process
//! that cannot finish a trial exits non-zero instead: the supervisor fails that trial with the
//! process's own last words and starts a fresh set of processes for the next one.

use crate::ipc::{self, Delivery, Ipc, IpcError, Pub, Sub, Topic};
use crate::msg::{ProcessKind, TrialEnd, TrialStart};
use crate::process::{termination_requested, watchdog_ping};
use crate::time::Backoff;
use crate::topics;
use iceoryx2::prelude::Node;
use std::time::{Duration, Instant};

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

/// Between trials a process polls for the next one this often once it has waited a while
/// (idle, it must not burn the core the analysis of the last trial runs on).
const IDLE_POLL: Duration = Duration::from_micros(500);
/// How long a process waits for the next trial at lockstep speed before polling at
/// [`IDLE_POLL`].
const EAGER_WAIT: Duration = Duration::from_millis(2);

/// A process's side of the trial boundary.
pub struct TrialPorts {
    start: Sub<TrialStart>,
    end: Pub<TrialEnd>,
    source: ProcessKind,
}

impl TrialPorts {
    /// Opens both topics on `node` for the process `source`.
    pub fn open(node: &Node<Ipc>, source: ProcessKind) -> Result<Self, IpcError> {
        Ok(Self {
            start: TrialStart::subscriber(node)?,
            end: TrialEnd::publisher(node, Delivery::Lossless)?,
            source,
        })
    }

    /// Waits for the next trial; `None` when SIGINT/SIGTERM arrives first (the set is over).
    pub fn next(&self) -> Option<TrialStart> {
        let started = Instant::now();
        let mut backoff = Backoff::new();
        loop {
            watchdog_ping();
            if termination_requested() {
                return None;
            }
            if let Some(t) = ipc::receive(&self.start) {
                return Some(t);
            }
            if started.elapsed() < EAGER_WAIT {
                backoff.snooze();
            } else {
                std::thread::sleep(IDLE_POLL);
            }
        }
    }

    /// Says that everything `trial` produced in this process is written. `false` if iceoryx2
    /// refused (the supervisor then times the trial out and names this process).
    pub fn done(&self, trial: &TrialStart) -> bool {
        ipc::send(
            &self.end,
            TrialEnd {
                sequence: trial.sequence,
                source: self.source as u32,
                reserved: 0,
            },
        )
    }
}

/// The supervisor's side of the trial boundary.
pub struct TrialAnnouncer {
    start: Pub<TrialStart>,
    end: Sub<TrialEnd>,
}

impl TrialAnnouncer {
    /// Opens both topics on the supervisor's `node`.
    pub fn open(node: &Node<Ipc>) -> Result<Self, IpcError> {
        Ok(Self {
            start: TrialStart::publisher(node, Delivery::Lossless)?,
            end: TrialEnd::subscriber(node)?,
        })
    }

    /// Announces `trial` to every process; `false` if iceoryx2 refused.
    pub fn announce(&self, trial: &TrialStart) -> bool {
        ipc::send(&self.start, *trial)
    }

    /// The next answer waiting, if any.
    pub fn answer(&self) -> Option<TrialEnd> {
        ipc::receive(&self.end)
    }
}
