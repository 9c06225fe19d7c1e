//! The 72-byte messages as bytes for the socket and pipe baselines: the same fields, little
//! endian, in the `#[repr(C)]` order (what a socket user would write).

use shared::msg::{MotorCommand, SensorSample};

/// Size of both messages on the wire.
pub const SIZE: usize = 72;
const _: () = assert!(core::mem::size_of::<SensorSample>() == SIZE);
const _: () = assert!(core::mem::size_of::<MotorCommand>() == SIZE);

fn put(buf: &mut [u8; SIZE], a: u64, b: u64, x: &[f64; 3], y: &[f64; 3], f: u32, r: u32) {
    buf[0..8].copy_from_slice(&a.to_le_bytes());
    buf[8..16].copy_from_slice(&b.to_le_bytes());
    for (i, v) in x.iter().chain(y.iter()).enumerate() {
        buf[16 + 8 * i..24 + 8 * i].copy_from_slice(&v.to_le_bytes());
    }
    buf[64..68].copy_from_slice(&f.to_le_bytes());
    buf[68..72].copy_from_slice(&r.to_le_bytes());
}

type Fields = (u64, u64, [f64; 3], [f64; 3], u32, u32);

fn get(buf: &[u8; SIZE]) -> Fields {
    let u = |i: usize| u64::from_le_bytes(buf[i..i + 8].try_into().expect("8 bytes"));
    let f = |i: usize| f64::from_le_bytes(buf[i..i + 8].try_into().expect("8 bytes"));
    let w = |i: usize| u32::from_le_bytes(buf[i..i + 4].try_into().expect("4 bytes"));
    (
        u(0),
        u(8),
        [f(16), f(24), f(32)],
        [f(40), f(48), f(56)],
        w(64),
        w(68),
    )
}

/// Encodes a sensor sample.
pub fn sensor_to(s: &SensorSample, buf: &mut [u8; SIZE]) {
    put(
        buf,
        s.cycle,
        s.timestamp_ns,
        &s.master_theta_rad,
        &s.slave_theta_rad,
        s.flags,
        s.reserved,
    );
}

/// Decodes a sensor sample.
pub fn sensor_from(buf: &[u8; SIZE]) -> SensorSample {
    let (cycle, timestamp_ns, master_theta_rad, slave_theta_rad, flags, reserved) = get(buf);
    SensorSample {
        cycle,
        timestamp_ns,
        master_theta_rad,
        slave_theta_rad,
        flags,
        reserved,
    }
}

/// Encodes a motor command.
pub fn command_to(c: &MotorCommand, buf: &mut [u8; SIZE]) {
    put(
        buf,
        c.cycle,
        c.sensor_timestamp_ns,
        &c.master_torque_nm,
        &c.slave_torque_nm,
        c.flags,
        c.tick_ns_low32,
    );
}

/// Decodes a motor command.
pub fn command_from(buf: &[u8; SIZE]) -> MotorCommand {
    let (cycle, sensor_timestamp_ns, master_torque_nm, slave_torque_nm, flags, tick_ns_low32) =
        get(buf);
    MotorCommand {
        cycle,
        sensor_timestamp_ns,
        master_torque_nm,
        slave_torque_nm,
        flags,
        tick_ns_low32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let s = SensorSample {
            cycle: 7,
            timestamp_ns: 123,
            master_theta_rad: [0.1, 0.2, 0.3],
            slave_theta_rad: [-0.1, -0.2, -0.3],
            flags: 4,
            reserved: 0,
        };
        let mut b = [0u8; SIZE];
        sensor_to(&s, &mut b);
        assert_eq!(sensor_from(&b), s);
        let c = MotorCommand {
            cycle: 7,
            sensor_timestamp_ns: 123,
            master_torque_nm: [1.0, 2.0, 3.0],
            slave_torque_nm: [4.0, 5.0, 6.0],
            flags: 2,
            tick_ns_low32: 99,
        };
        command_to(&c, &mut b);
        assert_eq!(command_from(&b), c);
    }
}
