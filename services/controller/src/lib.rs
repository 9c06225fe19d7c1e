//! The hard-realtime controller process: pseudo-differentiation, DOB, RFOB and the 4ch bilateral
//! law for a master–slave pair, with safety, every 1 ms.
//!
//! - [`core`]: the pure step (sample in, command and state out), unit-testable, allocation-free.
//! - [`io`]: the iceoryx2 ports.
//! - [`miss`]: the deadline-miss policy, a pure state machine the realtime loop feeds.
//! - [`rt`]: the loop in realtime or lockstep mode.

pub mod core;
pub mod io;
pub mod miss;
pub mod rt;
