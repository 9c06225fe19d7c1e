//! The one trait a driver implements, and the values that cross it.

use iceoryx2::prelude::Node;
use shared::clock::ClockMode;
use shared::ipc::{Ipc, IpcError};
use shared::msg::SensorSample;
use shared::params::JointVec;

/// Encoder angles of both robots, read at one instant. Units: rad, θ3 absolute (see
/// `shared::kinematics`), positive in the direction a positive torque moves the joint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Encoders {
    /// Master θ1..θ3, rad.
    pub master_rad: JointVec,
    /// Slave θ1..θ3, rad.
    pub slave_rad: JointVec,
}

/// Motor torques for both robots. Units: N·m, positive = increasing joint angle. What a
/// device receives is already clamped to the configured limits and finite.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Torques {
    /// Master τ1..τ3, N·m.
    pub master_nm: JointVec,
    /// Slave τ1..τ3, N·m.
    pub slave_nm: JointVec,
}

impl Torques {
    /// No torque on any joint.
    pub const ZERO: Self = Self {
        master_nm: [0.0; 3],
        slave_nm: [0.0; 3],
    };
}

/// What a device reports about a write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Applied {
    /// The device itself (its amplifiers) saturated at least one torque.
    pub saturated: bool,
}

/// Why a device operation failed. `Copy`, no strings: it can be raised in the 1 ms path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DeviceError {
    /// The device is not there (unplugged, not found, not calibrated).
    #[error("device not connected")]
    NotConnected,
    /// The vendor API returned an error code.
    #[error("device I/O error (vendor code {0:#x})")]
    Io(u32),
    /// The device reported a fault of its own (over-temperature, amplifier fault).
    #[error("device fault (vendor code {0:#x})")]
    Fault(u32),
    /// The device returned an angle that is NaN or infinite.
    #[error("the device returned a non-finite encoder angle")]
    NonFinite,
    /// The device has no more data (a replay ran past its recording).
    #[error("the device has no more samples")]
    Exhausted,
}

/// A hardware device: two 3-DOF arms (master, slave) with encoders and torque motors.
///
/// The kit calls, in this order: [`open_ports`](Device::open_ports) once,
/// [`enable`](Device::enable) once, then per cycle [`read_encoders`](Device::read_encoders),
/// [`is_finished`](Device::is_finished), [`published`](Device::published),
/// [`write_torques`](Device::write_torques); and [`disable`](Device::disable) exactly once
/// on every way out. The per-cycle methods run in the 1 ms path: they must not allocate,
/// block longer than the device's own transfer, or log synchronously.
pub trait Device {
    /// Short name for logs ("sim", "replay", "touch").
    fn name(&self) -> &'static str;

    /// Creates any extra iceoryx2 ports the driver publishes (the simulator's world topic).
    /// Set-up time; may allocate. The default has none.
    fn open_ports(&mut self, _node: &Node<Ipc>, _clock: ClockMode) -> Result<(), IpcError> {
        Ok(())
    }

    /// Powers the amplifiers (torque output on, zero torque). Called once, before the first
    /// read and before READY.
    fn enable(&mut self) -> Result<(), DeviceError> {
        Ok(())
    }

    /// Reads both robots' encoders now.
    fn read_encoders(&mut self) -> Result<Encoders, DeviceError>;

    /// Whether the sample just read is the last of a bounded run (the kit sets `FLAG_LAST`
    /// and stops after the command answering it).
    fn is_finished(&self) -> bool {
        false
    }

    /// Called right after the kit published `sample` (extra per-cycle publishing).
    fn published(&mut self, _sample: &SensorSample) {}

    /// Called when a run ends, however it ends, before the kit's zero-torque write after a
    /// signal or a failure (the simulator sends the world samples it still holds).
    fn run_ended(&mut self) {}

    /// Applies `torques` (clamped, finite) until the next write.
    fn write_torques(&mut self, torques: &Torques) -> Result<Applied, DeviceError>;

    /// Zero torque and amplifiers off. Called exactly once when the run ends, however it
    /// ends (after an explicit zero write on SIGTERM, a watchdog-ended or a failed run).
    fn disable(&mut self) -> Result<(), DeviceError> {
        Ok(())
    }
}
