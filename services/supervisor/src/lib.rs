//! The supervisor: starts the processes of a run in order (each must say READY before the
//! next starts), watches them, and stops them in order — on success, on the first failure, or
//! on SIGINT/SIGTERM — then removes the run's shared-memory files.
//!
//! - [`spawn`]: one child process with its log and readiness handshake.
//! - [`run`]: a set of children started, watched and stopped as one run.

pub mod run;
pub mod spawn;

pub use run::{Run, RunError, RunOutcome};
pub use spawn::{Child, ProcessSpec, SpawnError};
