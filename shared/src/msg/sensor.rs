//! `bilateral/hw/sensor` — hardware → controller, one per 1 ms cycle.

use iceoryx2::prelude::ZeroCopySend;

/// Encoder angles of both robots, read at one instant.
///
/// This is the hardware boundary: a real Touch driver publishes exactly this.
/// Units: rad; θ3 absolute (see `kinematics`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("bilateral::SensorSample::v1")]
#[repr(C)]
pub struct SensorSample {
    /// Control cycle this sample opens (0, 1, 2, … without gaps).
    pub cycle: u64,
    /// Monotonic time the encoders were read, ns (CLOCK_MONOTONIC in realtime mode,
    /// simulated time in lockstep).
    pub timestamp_ns: u64,
    /// Master encoder angles θm, rad.
    pub master_theta_rad: [f64; 3],
    /// Slave encoder angles θs, rad.
    pub slave_theta_rad: [f64; 3],
    /// Bit set of [`SensorSample`] `FLAG_*` values.
    pub flags: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

impl SensorSample {
    /// The hardware applied zero torque during the last period because commands stopped
    /// (its own watchdog).
    pub const FLAG_WATCHDOG_TRIPPED: u32 = 1 << 0;
    /// The hardware saturated at least one commanded torque.
    pub const FLAG_TORQUE_SATURATED: u32 = 1 << 1;
    /// This is the last sample of the run; the hardware stops after the reply.
    pub const FLAG_LAST: u32 = 1 << 2;
}

const _: () = assert!(core::mem::size_of::<SensorSample>() == 72);
