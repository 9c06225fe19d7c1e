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
    /// Low 32 bits of the CLOCK_MONOTONIC time, ns, of the controller tick that published
    /// this command (realtime; 0 in lockstep). A driver phasing its encoder read to the
    /// controller's clock recovers the whole time with [`MotorCommand::controller_tick_ns`].
    pub tick_ns_low32: u32,
}

impl MotorCommand {
    /// The controller is in safe stop (slave held, zero force command).
    pub const FLAG_SAFE_STOP: u32 = 1 << 0;
    /// The controller is ending the run; this is its last command.
    pub const FLAG_LAST: u32 = 1 << 1;

    /// The low 32 bits of a controller tick time, as carried in `tick_ns_low32` (a tick
    /// whose low word is 0 is sent 1 ns late: 0 means "no tick").
    #[inline]
    pub fn tick_low32(tick_ns: u64) -> u32 {
        (tick_ns as u32).max(1)
    }

    /// The controller tick that published this command, ns of CLOCK_MONOTONIC, given the
    /// time now: exact while the tick lies less than 4.29 s (2³² ns) in the past. `None` when
    /// the command carries no tick (lockstep).
    #[inline]
    pub fn controller_tick_ns(&self, now_ns: u64) -> Option<u64> {
        if self.tick_ns_low32 == 0 {
            return None;
        }
        let age = (now_ns as u32).wrapping_sub(self.tick_ns_low32) as u64;
        now_ns.checked_sub(age)
    }
}

const _: () = assert!(core::mem::size_of::<MotorCommand>() == 72);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controller_tick_is_recovered_across_the_low_word_wrapping() {
        // A tick just below a 2³² boundary, read back just after it.
        for tick in [5_000_000_123u64, (7u64 << 32) - 300, (1 << 40) + 17] {
            let c = MotorCommand {
                tick_ns_low32: MotorCommand::tick_low32(tick),
                ..MotorCommand::default()
            };
            for age in [0u64, 1_000, 999_999, 4_000_000_000] {
                assert_eq!(c.controller_tick_ns(tick + age), Some(tick), "age {age}");
            }
        }
        assert_eq!(MotorCommand::default().controller_tick_ns(1 << 40), None);
    }
}
