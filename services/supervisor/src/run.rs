//! A run: children started in order, watched together, stopped in order. While it runs, the
//! supervisor collects every event the processes publish (deadline misses, faults, safe stops)
//! and when each child exited, for the run's report.

use crate::spawn::{log_tail, Child, ProcessSpec, SpawnError};
use iceoryx2::prelude::Node;
use serde::Serialize;
use shared::ipc::{self, Ipc, Sub, Topic};
use shared::msg::{ControlEvent, ProcessKind, TrialStart};
use shared::process::termination_requested;
use shared::time::monotonic_ns;
use shared::trials::TrialAnnouncer;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Most events kept per run (a pathological run of misses is counted beyond this, not kept).
pub const MAX_EVENTS_KEPT: usize = 100_000;

/// How and when one child ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ChildExit {
    /// Role.
    pub role: &'static str,
    /// Exit status in words ("exit status: 0", "signal: 9 (SIGKILL)").
    pub status: String,
    /// Whether it exited 0.
    pub success: bool,
    /// Monotonic time it was seen to have exited, ns.
    pub at_ns: u64,
    /// Whether the supervisor stopped it (SIGTERM/SIGKILL) rather than it ending on its own.
    pub stopped_by_supervisor: bool,
}

/// What a run left for its report, whatever its outcome.
#[derive(Debug, Default)]
pub struct RunRecord {
    /// Monotonic time the first child was started, ns.
    pub started_ns: u64,
    /// Events the processes published, in arrival order.
    pub events: Vec<ControlEvent>,
    /// Events beyond [`MAX_EVENTS_KEPT`], counted only.
    pub events_dropped: u64,
    /// How each child ended.
    pub exits: Vec<ChildExit>,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunOutcome {
    /// Every child exited with status 0.
    Completed,
    /// SIGINT/SIGTERM reached the supervisor; children were stopped in order.
    Interrupted,
    /// The run went to its end, but these children (allowed to fail) died on the way.
    CompletedWithFailures(Vec<&'static str>),
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A child could not be started.
    #[error(transparent)]
    Spawn(#[from] SpawnError),
    /// A child failed; the others were stopped.
    #[error("{role} failed ({status}); its log ({}) ends:\n{log_tail}", log.display())]
    ChildFailed {
        /// Role.
        role: &'static str,
        /// Exit status.
        status: String,
        /// Its log.
        log: PathBuf,
        /// Last lines of its log.
        log_tail: String,
    },
    /// A serving run could not open the trial boundary, or iceoryx2 refused an announcement.
    #[error("the trial boundary of the set: {0}")]
    Trials(String),
    /// The run took longer than allowed.
    #[error("the run did not finish within {:.1} s; still running: {still_running}", limit.as_secs_f64())]
    Timeout {
        /// The limit.
        limit: Duration,
        /// Roles still running.
        still_running: String,
    },
}

/// A started run.
#[derive(Debug)]
pub struct Run {
    children: Vec<Child>,
    stop_after: Vec<Option<&'static str>>,
    may_fail: Vec<bool>,
    prefix: String,
    events: Option<(Sub<ControlEvent>, Node<Ipc>)>,
    serving: Option<Serving>,
    stopped: bool,
    record: RunRecord,
}

/// The trial boundary of a run whose processes serve trial after trial ([`Run::serve`]).
struct Serving {
    announcer: TrialAnnouncer,
    /// Who answers each trial, by role.
    answering: Vec<(&'static str, ProcessKind)>,
    /// The last trial announced.
    sequence: u64,
}

/// The process kind that answers for a role, if the role is one of the system's four.
impl std::fmt::Debug for Serving {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Serving")
            .field("answering", &self.answering)
            .field("sequence", &self.sequence)
            .finish_non_exhaustive()
    }
}

fn role_kind(role: &str) -> Option<ProcessKind> {
    match role {
        "hardware" => Some(ProcessKind::Hardware),
        "controller" => Some(ProcessKind::Controller),
        "recorder" => Some(ProcessKind::Recorder),
        "inference" => Some(ProcessKind::Inference),
        _ => None,
    }
}

/// Grace period between SIGTERM and SIGKILL when stopping.
const STOP_GRACE: Duration = Duration::from_secs(2);
/// While a served trial runs, how long the supervisor sleeps between looks at its children
/// when no answer wakes it: a killed process is named within this (and its trial fails).
const ANSWER_LOOK: Duration = Duration::from_millis(5);

impl Run {
    /// Removes stale resources of dead nodes under `prefix`, then starts `specs` in order
    /// (each READY before the next), with `BILATERAL_IOX_PREFIX=prefix` and logs in `log_dir`.
    pub fn start(
        specs: &[ProcessSpec],
        prefix: &str,
        log_dir: &Path,
        ready_timeout: Duration,
    ) -> Result<Self, RunError> {
        Self::launch(specs, prefix, log_dir, ready_timeout, false)
    }

    /// Like [`start`](Self::start), for processes that serve trial after trial (each started
    /// with its `--serve-trials` flag): nothing runs until [`trial`](Self::trial) announces
    /// one, and the processes live until [`finish`](Self::finish). Every role must be one of
    /// hardware, controller, recorder, inference.
    pub fn serve(
        specs: &[ProcessSpec],
        prefix: &str,
        log_dir: &Path,
        ready_timeout: Duration,
    ) -> Result<Self, RunError> {
        Self::launch(specs, prefix, log_dir, ready_timeout, true)
    }

    fn launch(
        specs: &[ProcessSpec],
        prefix: &str,
        log_dir: &Path,
        ready_timeout: Duration,
        serve: bool,
    ) -> Result<Self, RunError> {
        if let Ok((cleaned, _)) = shared::ipc::cleanup_dead_nodes(prefix) {
            if cleaned > 0 {
                tracing::info!(
                    "removed the resources of {cleaned} dead iceoryx2 nodes under {prefix}"
                );
            }
        }
        // Subscribed before any child starts, so no event is missed.
        let events = ipc::node("supervisor", prefix)
            .and_then(|node| Ok((ControlEvent::subscriber(&node)?, node)))
            .map_err(|e| tracing::warn!("the run's events will not be collected: {e}"))
            .ok();
        let serving = if serve {
            let node = events.as_ref().map(|(_, node)| node).ok_or_else(|| {
                RunError::Trials("the supervisor's iceoryx2 node could not be created".into())
            })?;
            let announcer =
                TrialAnnouncer::open(node).map_err(|e| RunError::Trials(e.to_string()))?;
            let answering = specs
                .iter()
                .map(|s| {
                    role_kind(s.role)
                        .map(|k| (s.role, k))
                        .ok_or_else(|| RunError::Trials(format!("{} cannot serve trials", s.role)))
                })
                .collect::<Result<_, _>>()?;
            Some(Serving {
                announcer,
                answering,
                sequence: 0,
            })
        } else {
            None
        };
        let mut run = Self {
            children: Vec::with_capacity(specs.len()),
            stop_after: specs.iter().map(|s| s.stop_after).collect(),
            may_fail: specs.iter().map(|s| s.continue_on_failure).collect(),
            prefix: prefix.to_string(),
            events,
            serving,
            stopped: false,
            record: RunRecord {
                started_ns: monotonic_ns(),
                ..RunRecord::default()
            },
        };
        let env = [(shared::ipc::PREFIX_ENV, prefix)];
        for spec in specs {
            match Child::start(spec, &env, log_dir, ready_timeout) {
                Ok(c) => run.children.push(c),
                Err(e) => {
                    run.stop();
                    return Err(e.into());
                }
            }
        }
        Ok(run)
    }

    /// Waits until every child has exited, the first one fails, a signal arrives, or `limit`
    /// passes. Children are always stopped and reaped when this returns, and the record of the
    /// run comes back whatever the outcome.
    pub fn wait(mut self, limit: Duration) -> (Result<RunOutcome, RunError>, RunRecord) {
        let outcome = self.watch(limit);
        self.drain_events();
        (outcome, std::mem::take(&mut self.record))
    }

    /// Serving runs: announces the next trial (its `sequence` is set here) and waits until
    /// every process answered it, one of them dies, a signal arrives, or `limit` passes. The
    /// record holds the events of this trial alone, timed from its announcement, and the exits
    /// of any process that ended. After an error or an interruption the processes are
    /// stopped and the run serves no more trials.
    pub fn trial(
        &mut self,
        trial: &TrialStart,
        limit: Duration,
    ) -> (Result<RunOutcome, RunError>, RunRecord) {
        self.drain_events();
        self.record = RunRecord {
            started_ns: monotonic_ns(),
            ..RunRecord::default()
        };
        let outcome = self.serve_trial(trial, limit);
        self.drain_events();
        (outcome, std::mem::take(&mut self.record))
    }

    fn serve_trial(&mut self, trial: &TrialStart, limit: Duration) -> Result<RunOutcome, RunError> {
        if self.stopped {
            return Err(RunError::Trials(
                "the processes of this set were stopped".into(),
            ));
        }
        let Some(serving) = self.serving.as_mut() else {
            return Err(RunError::Trials("this run does not serve trials".into()));
        };
        serving.sequence += 1;
        let mut trial = *trial;
        trial.sequence = serving.sequence;
        if !serving.announcer.announce(&trial) {
            let e = RunError::Trials(format!(
                "iceoryx2 refused to announce trial {}",
                trial.sequence
            ));
            self.stop();
            return Err(e);
        }
        let mut missing: Vec<(&'static str, ProcessKind)> = serving.answering.clone();
        let started = Instant::now();
        loop {
            let serving = self.serving.as_ref().expect("serving");
            while let Some(answer) = serving.announcer.answer() {
                if answer.sequence == trial.sequence {
                    missing.retain(|(_, kind)| *kind as u32 != answer.source);
                }
            }
            if missing.is_empty() {
                return Ok(RunOutcome::Completed);
            }
            if termination_requested() {
                self.stop();
                return Ok(RunOutcome::Interrupted);
            }
            self.drain_events();
            for i in 0..self.children.len() {
                if let Ok(Some(status)) = self.children[i].process.try_wait() {
                    self.note_exit(i, &status, false);
                    return Err(self.child_failed(i, &status));
                }
            }
            if started.elapsed() > limit {
                let err = RunError::Timeout {
                    limit,
                    still_running: missing
                        .iter()
                        .map(|(r, _)| *r)
                        .collect::<Vec<_>>()
                        .join(", "),
                };
                self.stop();
                return Err(err);
            }
            // Woken by each answer; otherwise a look every few ms for a dead child or the limit,
            // not every millisecond: each look takes a core from the two spinning processes.
            let serving = self.serving.as_ref().expect("serving");
            serving.announcer.wait_answer(ANSWER_LOOK);
        }
    }

    /// Serving runs: stops the processes in order (they are waiting for the next trial and
    /// exit 0 on SIGTERM) and returns how each ended. Whether they all ended cleanly is the
    /// `Result`: a process that did not is named with its status and log.
    pub fn finish(mut self) -> (Result<(), RunError>, RunRecord) {
        self.drain_events();
        self.record = RunRecord {
            started_ns: monotonic_ns(),
            ..RunRecord::default()
        };
        self.stop();
        let failed = self
            .record
            .exits
            .iter()
            .find(|x| !x.success)
            .and_then(|x| {
                self.children
                    .iter()
                    .find(|c| c.role == x.role)
                    .map(|c| (x, c))
            })
            .map(|(x, c)| RunError::ChildFailed {
                role: c.role,
                status: x.status.clone(),
                log: c.log.clone(),
                log_tail: log_tail(&c.log, 15),
            });
        (failed.map_or(Ok(()), Err), std::mem::take(&mut self.record))
    }

    /// Child `i` ended during the run: the error that names it with its log's last lines,
    /// after the survivors had a moment to report what they saw (safe stop, lost peers) and
    /// were stopped in order.
    fn child_failed(&mut self, i: usize, status: &std::process::ExitStatus) -> RunError {
        let c = &self.children[i];
        let err = RunError::ChildFailed {
            role: c.role,
            status: crate::spawn::describe_exit(status),
            log: c.log.clone(),
            log_tail: log_tail(&c.log, 15),
        };
        std::thread::sleep(Duration::from_millis(20));
        self.drain_events();
        self.stop();
        err
    }

    /// Each child's role and log file.
    pub fn logs(&self) -> Vec<(&'static str, PathBuf)> {
        self.children
            .iter()
            .map(|c| (c.role, c.log.clone()))
            .collect()
    }

    fn drain_events(&mut self) {
        let Some((sub, _)) = &self.events else {
            return;
        };
        while let Some(e) = ipc::receive(sub) {
            if self.record.events.len() < MAX_EVENTS_KEPT {
                self.record.events.push(e);
            } else {
                self.record.events_dropped += 1;
            }
        }
    }

    fn note_exit(&mut self, i: usize, status: &std::process::ExitStatus, by_us: bool) {
        let role = self.children[i].role;
        if self.record.exits.iter().any(|e| e.role == role) {
            return;
        }
        self.record.exits.push(ChildExit {
            role,
            status: crate::spawn::describe_exit(status),
            success: status.success(),
            at_ns: monotonic_ns(),
            stopped_by_supervisor: by_us,
        });
    }

    fn watch(&mut self, limit: Duration) -> Result<RunOutcome, RunError> {
        let started = Instant::now();
        let mut done = vec![false; self.children.len()];
        let mut told_to_stop = vec![false; self.children.len()];
        let mut failed: Vec<&'static str> = Vec::new();
        loop {
            if termination_requested() {
                self.stop();
                return Ok(RunOutcome::Interrupted);
            }
            self.drain_events();
            for i in 0..self.children.len() {
                if done[i] {
                    continue;
                }
                if let Ok(Some(status)) = self.children[i].process.try_wait() {
                    done[i] = true;
                    self.note_exit(i, &status, told_to_stop[i]);
                    if !status.success() && self.may_fail[i] {
                        let role = self.children[i].role;
                        tracing::warn!("{role} died ({status}); the run goes on without it");
                        failed.push(role);
                    } else if !status.success() {
                        return Err(self.child_failed(i, &status));
                    }
                }
            }
            for i in 0..self.children.len() {
                let Some(after) = self.stop_after[i] else {
                    continue;
                };
                let served_done = self
                    .children
                    .iter()
                    .zip(&done)
                    .any(|(c, d)| c.role == after && *d);
                if served_done && !done[i] && !told_to_stop[i] {
                    self.children[i].terminate();
                    told_to_stop[i] = true;
                }
            }
            if done.iter().all(|d| *d) {
                self.cleanup();
                return Ok(if failed.is_empty() {
                    RunOutcome::Completed
                } else {
                    RunOutcome::CompletedWithFailures(failed)
                });
            }
            if started.elapsed() > limit {
                let still: Vec<&str> = self
                    .children
                    .iter()
                    .zip(&done)
                    .filter(|(_, d)| !**d)
                    .map(|(c, _)| c.role)
                    .collect();
                let err = RunError::Timeout {
                    limit,
                    still_running: still.join(", "),
                };
                self.stop();
                return Err(err);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// PIDs of the children by role (for fault-injection tests and reports).
    pub fn pids(&self) -> Vec<(&'static str, u32)> {
        self.children
            .iter()
            .map(|c| (c.role, c.process.id()))
            .collect()
    }

    /// Stops the children in a safe order: inference and controller first (the hardware's
    /// watchdog then applies zero torque on its own), the hardware next, the recorder last (it
    /// drains what is queued and closes its file). SIGTERM, then SIGKILL after a grace period.
    fn stop(&mut self) {
        self.stopped = true;
        let order: Vec<usize> = {
            let mut idx: Vec<usize> = (0..self.children.len()).collect();
            idx.sort_by_key(|&i| match self.children[i].role {
                "inference" => 0,
                "controller" => 1,
                "recorder" => 3,
                _ => 2,
            });
            idx
        };
        for i in order {
            if let Ok(Some(status)) = self.children[i].process.try_wait() {
                self.note_exit(i, &status, false);
                continue;
            }
            self.children[i].terminate();
            let t = Instant::now();
            while t.elapsed() < STOP_GRACE {
                if matches!(self.children[i].process.try_wait(), Ok(Some(_))) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            if !matches!(self.children[i].process.try_wait(), Ok(Some(_))) {
                tracing::warn!(
                    "{} ignored SIGTERM for {:?}; killing it",
                    self.children[i].role,
                    STOP_GRACE
                );
                self.children[i].kill();
            }
            if let Ok(Some(status)) = self.children[i].process.try_wait() {
                self.note_exit(i, &status, true);
            }
        }
        self.cleanup();
    }

    fn cleanup(&mut self) {
        self.drain_events();
        // The supervisor's own node goes first: files are removed only once no node lives.
        self.serving = None;
        self.events = None;
        match shared::ipc::remove_run_files(&self.prefix) {
            Ok(_) => {}
            Err(e) => tracing::warn!("could not remove the run's shared memory: {e}"),
        }
    }
}

impl Drop for Run {
    /// A run dropped while its processes live (an early return, a panic) stops them in order.
    fn drop(&mut self) {
        if !self.stopped
            && self
                .children
                .iter_mut()
                .any(|c| matches!(c.process.try_wait(), Ok(None)))
        {
            self.stop();
        }
    }
}
