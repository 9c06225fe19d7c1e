//! The crate every process of the bilateral system links: the message contract and topics,
//! Table I parameters, Touch kinematics, the control blocks of the paper (pseudo-differentiation,
//! DOB, RFOB, 4ch law), task geometry and conditions, and time keeping.
//!
//! Only what a realtime process needs lives here: the dataset files are the `dataset` crate's,
//! the judges, summaries, plots and reports that read a finished run are the `analysis`
//! crate's.

pub mod clock;
pub mod config;
pub mod control;
pub mod ipc;
pub mod kinematics;
pub mod msg;
pub mod params;
pub mod process;
pub mod realtime;
pub mod settings;
pub mod task;
pub mod time;
pub mod timing;
pub mod topics;
pub mod trials;

pub use params::{JointVec, JOINTS};
