//! A run: children started in order, watched together, stopped in order.

use crate::spawn::{log_tail, Child, ProcessSpec, SpawnError};
use shared::process::termination_requested;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunOutcome {
    /// Every child exited with status 0.
    Completed,
    /// SIGINT/SIGTERM reached the supervisor; children were stopped in order.
    Interrupted,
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
    prefix: String,
}

/// Grace period between SIGTERM and SIGKILL when stopping.
const STOP_GRACE: Duration = Duration::from_secs(2);

impl Run {
    /// Removes stale resources of dead nodes under `prefix`, then starts `specs` in order
    /// (each READY before the next), with `BILATERAL_IOX_PREFIX=prefix` and logs in `log_dir`.
    pub fn start(
        specs: &[ProcessSpec],
        prefix: &str,
        log_dir: &Path,
        ready_timeout: Duration,
    ) -> Result<Self, RunError> {
        if let Ok((cleaned, _)) = shared::ipc::cleanup_dead_nodes(prefix) {
            if cleaned > 0 {
                tracing::info!(
                    "removed the resources of {cleaned} dead iceoryx2 nodes under {prefix}"
                );
            }
        }
        let mut run = Self {
            children: Vec::with_capacity(specs.len()),
            stop_after: specs.iter().map(|s| s.stop_after).collect(),
            prefix: prefix.to_string(),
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
    /// passes. Children are always stopped and reaped when this returns.
    pub fn wait(mut self, limit: Duration) -> Result<RunOutcome, RunError> {
        let started = Instant::now();
        let mut done = vec![false; self.children.len()];
        let mut told_to_stop = vec![false; self.children.len()];
        loop {
            if termination_requested() {
                self.stop();
                return Ok(RunOutcome::Interrupted);
            }
            for (i, c) in self.children.iter_mut().enumerate() {
                if done[i] {
                    continue;
                }
                if let Ok(Some(status)) = c.process.try_wait() {
                    done[i] = true;
                    if !status.success() {
                        let err = RunError::ChildFailed {
                            role: c.role,
                            status: status.to_string(),
                            log: c.log.clone(),
                            log_tail: log_tail(&c.log, 15),
                        };
                        self.stop();
                        return Err(err);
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
                return Ok(RunOutcome::Completed);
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
            let c = &mut self.children[i];
            if matches!(c.process.try_wait(), Ok(Some(_))) {
                continue;
            }
            c.terminate();
            let t = Instant::now();
            while t.elapsed() < STOP_GRACE {
                if matches!(c.process.try_wait(), Ok(Some(_))) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            if !matches!(c.process.try_wait(), Ok(Some(_))) {
                tracing::warn!(
                    "{} ignored SIGTERM for {:?}; killing it",
                    c.role,
                    STOP_GRACE
                );
                c.kill();
            }
        }
        self.cleanup();
    }

    fn cleanup(&mut self) {
        match shared::ipc::remove_run_files(&self.prefix) {
            Ok(_) => {}
            Err(e) => tracing::warn!("could not remove the run's shared memory: {e}"),
        }
    }
}
