//! The `bilateral` command's library: the CLI's orchestration of the real processes.
//!
//! - [`binaries`]: where the process executables are (beside the running one).
//! - [`model`]: a model file checked against its contract by `bilateral-inference --check`.
//! - [`trial`]: one trial through the supervisor (its processes' arguments, its folder).
//! - [`set`]: a set of trials (`teleop`, `run`), resumable.
//! - [`eval`]: a validation sweep, several trials at a time.
//! - [`lock`]: one writer per run folder (an advisory lock held for the whole set).
//! - [`export`]: sets out to LeRobot, robomimic and ACT (the Python exporter, run in `.venv`).
//!
//! What reads a finished run (judges, summaries, plots, reports, tables) is the `analysis`
//! crate's; the driver-conformance suite is `driver-conformance`'s.

pub mod binaries;
pub mod eval;
pub mod export;
pub mod lock;
pub mod model;
pub mod set;
pub mod trial;
