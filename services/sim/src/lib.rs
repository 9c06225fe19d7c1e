//! Simulated hardware for the bilateral teleoperation system: two Touch-like 3-DOF arms, the
//! objects on the slave's table (paper, ruler) and the tool it holds, and the person at the
//! master — as a pure library with an explicit [`Simulator::step`], no I/O and no clock.
//!
//! A thin process wrapper hands it to the driver kit as one [`driver_kit::Device`]
//! ([`io::SimDevice`]), so it speaks exactly the topics a real Touch driver speaks: the kit
//! publishes the quantised encoder angles of [`Simulator::sensor`], receives a
//! [`MotorCommand`](shared::msg::MotorCommand) and the device calls [`Simulator::step`]; the
//! device also publishes [`Simulator::world`] (ground truth only a simulator knows).
//!
//! Modules: [`plant`] (arm dynamics, friction, saturation, encoders), [`contact`] (penalty
//! contact with stiction), [`tool`] and [`world`] (what is on the table, ink marks),
//! [`plan`] (the person's minimum-jerk plan per task) and [`operator`] (hand impedance, force
//! regulation with a human delay, tremor).

pub mod config;
pub mod contact;
pub mod error;
pub mod io;
pub mod operator;
pub mod plan;
pub mod plant;
pub mod simulator;
pub mod tool;
pub mod world;

pub use config::{OperatorMode, OperatorParams, PlantVariation, SimConfig};
pub use error::SimError;
pub use simulator::{Simulator, StepReport};
pub use tool::{Tool, ToolKind};
pub use world::TraceMark;
