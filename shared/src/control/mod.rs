//! The control blocks of the paper as plain structs: no I/O, no clock, no allocation.
//! All are discretised at the 1 ms control period by backward Euler (see [`filter`]).

pub mod bilateral;
pub mod dob;
pub mod filter;
pub mod observer;
pub mod perturbation;
pub mod pseudo_diff;
pub mod rfob;

pub use bilateral::{FourChannelLaw, Response};
pub use dob::DisturbanceObserver;
pub use filter::LowPass;
pub use observer::{Observation, RobotObserver};
pub use perturbation::{PerturbationConfig, SlavePerturbation};
pub use pseudo_diff::PseudoDifferentiator;
pub use rfob::ReactionForceObserver;
