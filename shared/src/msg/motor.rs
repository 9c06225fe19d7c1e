//! `bilateral/hw/command` — controller → hardware, one per 1 ms cycle.

use iceoryx2::prelude::ZeroCopySend;

/// Motor torques for both robots, to be applied until the next command.
/// Units: N·m, positive in the direction of increasing joint angle.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("bilateral::MotorCommand::v1")]
#[repr(C)]
pub struct MotorCommand {
    /// Cycle of the sensor sample this command answers.
    pub cycle: u64,
    /// Timestamp of that sensor sample, ns (so end-to-end latency is measurable).
    pub sensor_timestamp_ns: u64,
    /// Master motor torques, N·m.
    pub master_torque_nm: [f64; 3],
    /// Slave motor torques, N·m.
    pub slave_torque_nm: [f64; 3],
    /// Bit set of `FLAG_*` values.
    pub flags: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

impl MotorCommand {
    /// The controller is in safe stop (slave held, zero force command).
    pub const FLAG_SAFE_STOP: u32 = 1 << 0;
    /// The controller is ending the run; this is its last command.
    pub const FLAG_LAST: u32 = 1 << 1;
}

const _: () = assert!(core::mem::size_of::<MotorCommand>() == 72);
