//! One supervised child: spawned with its stderr in a log file and its stdout read for the
//! readiness line.

use shared::process::READY_LINE;
use std::ffi::OsString;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// What to start.
#[derive(Debug, Clone)]
pub struct ProcessSpec {
    /// Role in the run ("sim", "controller", "recorder", …), used in messages and log names.
    pub role: &'static str,
    /// Executable.
    pub program: PathBuf,
    /// Arguments.
    pub args: Vec<OsString>,
    /// A serving child (inference) that runs until the child of this role has exited; it is
    /// then stopped with SIGTERM and must exit 0.
    pub stop_after: Option<&'static str>,
    /// Whether the run goes on when this child dies (its death is recorded in the report).
    pub continue_on_failure: bool,
}

/// Why a child could not be started.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// The executable could not be run.
    #[error("cannot start {role} ({}): {source}", program.display())]
    Exec {
        /// Role.
        role: &'static str,
        /// Executable.
        program: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// The log file could not be created.
    #[error("cannot create the log {}: {source}", path.display())]
    Log {
        /// Log path.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// The child exited before it was ready.
    #[error("{role} exited before it was ready ({status}); its log ends:\n{log_tail}")]
    DiedBeforeReady {
        /// Role.
        role: &'static str,
        /// Exit status.
        status: String,
        /// Last lines of its log.
        log_tail: String,
    },
    /// The child did not say READY in time.
    #[error("{role} was not ready after {:.1} s; its log ends:\n{log_tail}", waited.as_secs_f64())]
    NotReady {
        /// Role.
        role: &'static str,
        /// How long we waited.
        waited: Duration,
        /// Last lines of its log.
        log_tail: String,
    },
}

/// A running child.
#[derive(Debug)]
pub struct Child {
    /// Role.
    pub role: &'static str,
    /// The OS process.
    pub process: std::process::Child,
    /// Its stderr log.
    pub log: PathBuf,
}

/// An exit status in words, with what our own exit codes mean (a full disk: the process's
/// log may be empty, the status still says why).
pub fn describe_exit(status: &std::process::ExitStatus) -> String {
    match status.code().and_then(shared::process::exit_reason) {
        Some(reason) => format!("{status}: {reason}"),
        None => status.to_string(),
    }
}

/// The last `lines` lines of a log file (for error messages).
pub fn log_tail(path: &Path, lines: usize) -> String {
    let Ok(mut f) = std::fs::File::open(path) else {
        return String::from("(no log)");
    };
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    let _ = f.seek(SeekFrom::Start(len.saturating_sub(8192)));
    let mut text = String::new();
    let _ = f.read_to_string(&mut text);
    let all: Vec<&str> = text.lines().collect();
    if all.iter().all(|l| l.trim().is_empty()) {
        // Said plainly: a process that died without a word (killed, exec'd a program that
        // prints nothing, or could not write its log on a full disk) must not read as a cut-off
        // message.
        return String::from("(the log is empty: the process wrote nothing before it ended)");
    }
    all[all.len().saturating_sub(lines)..].join("\n")
}

impl Child {
    /// Starts `spec` with `env` added, its stderr in `log_dir/<role>.log`, and waits until it
    /// prints READY on stdout.
    pub fn start(
        spec: &ProcessSpec,
        env: &[(&str, &str)],
        log_dir: &Path,
        ready_timeout: Duration,
    ) -> Result<Self, SpawnError> {
        let log = log_dir.join(format!("{}.log", spec.role));
        let log_file = std::fs::File::create(&log).map_err(|source| SpawnError::Log {
            path: log.clone(),
            source,
        })?;
        let mut cmd = Command::new(&spec.program);
        cmd.args(&spec.args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(log_file);
        for (k, v) in env {
            cmd.env(k, v);
        }
        // The child asks for SIGTERM when we die (shared::process::install_termination_handler).
        cmd.env(
            shared::process::SUPERVISOR_PID_ENV,
            std::process::id().to_string(),
        );
        let mut process = cmd.spawn().map_err(|source| SpawnError::Exec {
            role: spec.role,
            program: spec.program.clone(),
            source,
        })?;
        let stdout = process.stdout.take().expect("stdout is piped");
        let (tx, rx) = mpsc::channel();
        // A reader thread, so a child that never prints cannot block the supervisor; it keeps
        // draining stdout for the child's lifetime so the pipe never fills.
        std::thread::spawn(move || {
            let mut ready_sent = false;
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if !ready_sent && line.trim() == READY_LINE {
                    ready_sent = true;
                    let _ = tx.send(());
                }
            }
        });
        let mut child = Self {
            role: spec.role,
            process,
            log,
        };
        let step = Duration::from_millis(5);
        let started = std::time::Instant::now();
        loop {
            match rx.recv_timeout(step) {
                Ok(()) => return Ok(child),
                // stdout closed without READY: the child is exiting; give it a moment to be
                // reaped so the error says how it ended.
                Err(mpsc::RecvTimeoutError::Disconnected) => std::thread::sleep(step),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
            }
            if let Ok(Some(status)) = child.process.try_wait() {
                return Err(SpawnError::DiedBeforeReady {
                    role: spec.role,
                    status: describe_exit(&status),
                    log_tail: log_tail(&child.log, 15),
                });
            }
            let waited = started.elapsed();
            if waited >= ready_timeout {
                child.kill();
                return Err(SpawnError::NotReady {
                    role: spec.role,
                    waited,
                    log_tail: log_tail(&child.log, 15),
                });
            }
        }
    }

    /// Sends SIGTERM (an orderly stop).
    pub fn terminate(&self) {
        let pid = nix::unistd::Pid::from_raw(self.process.id() as i32);
        let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
    }

    /// Kills the child and reaps it.
    pub fn kill(&mut self) {
        let _ = self.process.kill();
        let _ = self.process.wait();
    }
}

#[cfg(test)]
mod exit_tests {
    use super::describe_exit;

    #[test]
    fn a_full_disk_exit_says_so_even_with_an_empty_log() {
        let status = |code: i32| {
            std::process::Command::new("sh")
                .args(["-c", &format!("exit {code}")])
                .status()
                .unwrap()
        };
        let full = describe_exit(&status(i32::from(shared::process::EXIT_NO_SPACE)));
        assert!(
            full.contains("exit status: 28") && full.contains("no space left on the device"),
            "{full}"
        );
        assert_eq!(describe_exit(&status(1)), "exit status: 1");
    }
}
