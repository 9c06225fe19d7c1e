//! The inference process: an ONNX-exported LSTM policy, checked against its contract
//! (`onnx/CONTRACT.md`) before the run, stepped every 20 ms on the controller's newest state,
//! publishing the slave's command values. A non-finite or out-of-range prediction is never sent
//! as a command: an invalid command reports it and the controller holds the slave.
#![warn(missing_docs)]

pub mod contract;
pub mod io;
pub mod policy;
pub mod rt;
pub mod session;
