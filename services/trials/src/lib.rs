//! Trials through the real processes, for the `bilateral` command and anything else that runs
//! them: the orchestration between a validated request and the supervisor.
//!
//! - [`binaries`]: where the process executables are (beside the running one).
//! - [`model`]: a model file checked against its contract by `bilateral-inference --check`.
//! - [`trial`]: one trial through the supervisor (its processes' arguments, its folder).
//! - [`set`]: a set of trials (`teleop`, `run`), resumable.
//! - [`eval`]: a validation sweep, several trials at a time.
//! - [`lock`]: one writer per run folder (an advisory lock held for the whole set).
//!
//! What reads a finished run (judges, summaries, plots, reports, tables) is the `analysis`
//! crate's; the processes' lifecycle within one trial (spawn, READY, watch, stop) is the
//! `supervisor`'s.

pub mod binaries;
pub mod eval;
pub mod lock;
pub mod model;
pub mod set;
pub mod trial;
