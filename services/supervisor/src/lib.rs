//! The supervisor: starts the processes of a run in order (each must say READY before the
//! next starts), watches them, and stops them in order — on success, on the first failure, or
//! on SIGINT/SIGTERM — then removes the run's shared-memory files.
//!
//! - [`spawn`]: one child process with its log and readiness handshake.
//! - [`run`]: a set of children started, watched and stopped as one run, its events collected.
//! - [`events`]: what a run's processes reported, written to its folder (`events.json`); the
//!   deadline-miss report built from it lives in the offline `analysis` crate.
//!
//! The system's TOML configuration, which the supervisor hands to every process, is
//! `shared::config`: the processes read it too.

pub mod events;
pub mod run;
pub mod spawn;

pub use events::EventLog;
pub use run::{ChildExit, Run, RunError, RunOutcome, RunRecord};
pub use spawn::{Child, ProcessSpec, SpawnError};
