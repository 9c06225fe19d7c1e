//! Fixed-size `#[repr(C)]` messages, one file per topic. Every message carries the control-cycle
//! counter it belongs to, so gaps, staleness and ordering can be checked by any receiver.

mod event;
mod model;
mod motor;
mod sensor;
mod state;
mod trial;
mod world;

pub use event::{ControlEvent, ControlMode, EventKind, FaultFlags, ProcessKind};
pub use model::{ModelCommand, ModelFault};
pub use motor::MotorCommand;
pub use sensor::SensorSample;
pub use state::{BilateralState, RobotState};
pub use trial::{TrialEnd, TrialStart, TrialTooLong, TRIAL_CONDITION_BYTES, TRIAL_FOLDER_BYTES};
pub use world::{WorldBatch, WorldSample, WORLD_BATCH};
