//! Two Touch devices (master, slave) as one [`driver_kit::Device`] — a **skeleton**: it
//! compiles and links (feature `stub`), but it has never run on a device. The HD API runs
//! its own 1 kHz servo thread; the kit runs its loop in ours. They meet in a [`Slot`]
//! (atomics only: the servo callback never blocks or allocates): the callback reads both
//! devices' joint angles into it and applies the torques it holds; the kit's
//! `read_encoders` / `write_torques` copy out and in.
//!
//! Conventions to verify on the bench (the conformance suite's "units and signs" check does):
//! HD joint angles are rad with θ3 *relative* to the upper arm, the project's θ3 is
//! absolute: θ3,abs = θ2 + θ3,rel; by virtual work the torques map back as
//! τ_rel = (τ1, τ2 + τ3, τ3). HD joint torques are mN·m. Per-joint signs and zero offsets
//! are in [`Calibration`].

use crate::hd::*;
use driver_kit::{Applied, Device, DeviceError, Encoders, Torques};
use shared::params::JointVec;
use shared::time::monotonic_ns;
use std::ffi::{c_void, CString};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};

/// The servo thread zeroes the torque on its own when the kit has not written for this long
/// (a second watchdog, below the kit's, for a hung driver process).
const SERVO_WATCHDOG_NS: u64 = 20_000_000;

/// Per-robot sign and zero offset of each HD joint angle, applied before the θ3 conversion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// +1 or −1 per joint, [master, slave].
    pub sign: [JointVec; 2],
    /// Added to the HD angle, rad, [master, slave].
    pub offset_rad: [JointVec; 2],
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            sign: [[1.0; 3]; 2],
            offset_rad: [[0.0; 3]; 2],
        }
    }
}

/// What the servo thread and the kit's thread share.
#[derive(Default)]
struct Slot {
    /// Even: stable; odd: the servo thread is writing the angles.
    seq: AtomicU64,
    /// f64 bits, [master θ1..3, slave θ1..3] as the HD reports them.
    angles: [AtomicU64; 6],
    /// f64 bits, N·m in the project's convention.
    torques: [AtomicU64; 6],
    /// When the kit last wrote torques, CLOCK_MONOTONIC ns.
    written_ns: AtomicU64,
    /// First HD error seen in the servo thread (0: none).
    error: AtomicU32,
    /// Servo ticks so far.
    ticks: AtomicU64,
    /// The callback should unschedule itself.
    stop: AtomicBool,
    handles: [AtomicU32; 2],
}

/// Converts project torques (θ3 absolute) to HD joint torques (θ3 relative), mN·m.
fn to_hd_mnm(t: &JointVec, sign: &JointVec) -> JointVec {
    let rel = [t[0], t[1] + t[2], t[2]];
    [
        1e3 * sign[0] * rel[0],
        1e3 * sign[1] * rel[1],
        1e3 * sign[2] * rel[2],
    ]
}

/// The 1 kHz servo callback: read angles, apply torques, for both devices.
unsafe extern "C" fn servo(user: *mut c_void) -> HDCallbackCode {
    // SAFETY: `user` is the `Slot` boxed in `TouchPair`, which unschedules this callback
    // before the box is dropped.
    let slot = unsafe { &*(user as *const Slot) };
    if slot.stop.load(Ordering::Acquire) {
        return HD_CALLBACK_DONE;
    }
    let fresh =
        monotonic_ns().saturating_sub(slot.written_ns.load(Ordering::Acquire)) < SERVO_WATCHDOG_NS;
    slot.seq.fetch_add(1, Ordering::AcqRel);
    for robot in 0..2 {
        let hhd = slot.handles[robot].load(Ordering::Relaxed);
        let mut q = [0.0f64; 3];
        let mut tau = [0.0f64; 3];
        if fresh {
            for (j, t) in tau.iter_mut().enumerate() {
                *t = f64::from_bits(slot.torques[3 * robot + j].load(Ordering::Relaxed));
            }
        }
        // SAFETY: HD calls from its own servo thread, inside a frame, with 3-double buffers
        // as HD_CURRENT_JOINT_ANGLES / HD_CURRENT_JOINT_TORQUE require.
        unsafe {
            hdBeginFrame(hhd);
            hdMakeCurrentDevice(hhd);
            hdGetDoublev(HD_CURRENT_JOINT_ANGLES, q.as_mut_ptr());
            hdSetDoublev(HD_CURRENT_JOINT_TORQUE, tau.as_ptr());
            hdEndFrame(hhd);
        }
        for (j, v) in q.iter().enumerate() {
            slot.angles[3 * robot + j].store(v.to_bits(), Ordering::Relaxed);
        }
        // SAFETY: plain query of the HD error stack.
        let e = unsafe { hdGetError() };
        if e.errorCode != HD_SUCCESS {
            let _ =
                slot.error
                    .compare_exchange(0, e.errorCode, Ordering::AcqRel, Ordering::Relaxed);
        }
    }
    slot.seq.fetch_add(1, Ordering::AcqRel);
    slot.ticks.fetch_add(1, Ordering::Release);
    HD_CALLBACK_CONTINUE
}

/// Two Touch devices driven through the HD API.
pub struct TouchPair {
    names: [CString; 2],
    calibration: Calibration,
    slot: Box<Slot>,
    scheduled: Option<HDSchedulerHandle>,
}

impl TouchPair {
    /// Devices named as in `Touch Setup` (e.g. "Master", "Slave"); nothing is opened yet.
    pub fn new(master: &str, slave: &str, calibration: Calibration) -> anyhow::Result<Self> {
        Ok(Self {
            names: [CString::new(master)?, CString::new(slave)?],
            calibration,
            slot: Box::default(),
            scheduled: None,
        })
    }

    /// Stores torques (HD convention, mN·m) for the servo thread.
    fn store(&self, master: &JointVec, slave: &JointVec) {
        let c = &self.calibration;
        let (m, s) = (to_hd_mnm(master, &c.sign[0]), to_hd_mnm(slave, &c.sign[1]));
        for j in 0..3 {
            self.slot.torques[j].store(m[j].to_bits(), Ordering::Relaxed);
            self.slot.torques[3 + j].store(s[j].to_bits(), Ordering::Relaxed);
        }
        self.slot
            .written_ns
            .store(monotonic_ns(), Ordering::Release);
    }
}

impl Device for TouchPair {
    fn name(&self) -> &'static str {
        "touch"
    }

    fn enable(&mut self) -> Result<(), DeviceError> {
        for (robot, name) in self.names.iter().enumerate() {
            // SAFETY: a valid NUL-terminated name; HD returns HD_INVALID_HANDLE on failure.
            let hhd = unsafe { hdInitDevice(name.as_ptr()) };
            if hhd == HD_INVALID_HANDLE {
                return Err(DeviceError::NotConnected);
            }
            self.slot.handles[robot].store(hhd, Ordering::Relaxed);
            // SAFETY: `hhd` is open; enable the motors (torques are zero until written).
            unsafe {
                hdMakeCurrentDevice(hhd);
                hdEnable(HD_FORCE_OUTPUT);
            }
        }
        self.store(&[0.0; 3], &[0.0; 3]);
        let user = &*self.slot as *const Slot as *mut c_void;
        // SAFETY: `servo` only reads `Slot` through atomics; the box outlives the schedule
        // (unscheduled in `disable` and in `Drop`).
        unsafe {
            self.scheduled = Some(hdScheduleAsynchronous(
                Some(servo),
                user,
                HD_DEFAULT_SCHEDULER_PRIORITY,
            ));
            hdStartScheduler();
        }
        let t0 = monotonic_ns();
        while self.slot.ticks.load(Ordering::Acquire) == 0 {
            if monotonic_ns() - t0 > 1_000_000_000 {
                return Err(DeviceError::NotConnected);
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        Ok(())
    }

    fn read_encoders(&mut self) -> Result<Encoders, DeviceError> {
        let e = self.slot.error.load(Ordering::Acquire);
        if e != 0 {
            return Err(DeviceError::Io(e));
        }
        let raw = loop {
            let s0 = self.slot.seq.load(Ordering::Acquire);
            let v: [f64; 6] = std::array::from_fn(|i| {
                f64::from_bits(self.slot.angles[i].load(Ordering::Relaxed))
            });
            if s0.is_multiple_of(2) && self.slot.seq.load(Ordering::Acquire) == s0 {
                break v;
            }
            std::hint::spin_loop();
        };
        let c = &self.calibration;
        let joint = |robot: usize| {
            let q: JointVec = std::array::from_fn(|j| {
                c.sign[robot][j] * (raw[3 * robot + j] + c.offset_rad[robot][j])
            });
            [q[0], q[1], q[1] + q[2]] // θ3 absolute
        };
        Ok(Encoders {
            master_rad: joint(0),
            slave_rad: joint(1),
        })
    }

    fn write_torques(&mut self, t: &Torques) -> Result<Applied, DeviceError> {
        self.store(&t.master_nm, &t.slave_nm);
        Ok(Applied::default())
    }

    fn disable(&mut self) -> Result<(), DeviceError> {
        self.store(&[0.0; 3], &[0.0; 3]);
        std::thread::sleep(std::time::Duration::from_millis(3)); // ≥ 2 servo ticks at zero
        self.stop_servo();
        Ok(())
    }
}

impl TouchPair {
    fn stop_servo(&mut self) {
        let Some(handle) = self.scheduled.take() else {
            return;
        };
        self.slot.stop.store(true, Ordering::Release);
        // SAFETY: the handle came from hdScheduleAsynchronous; the devices are open.
        unsafe {
            hdStopScheduler();
            hdUnschedule(handle);
            for robot in 0..2 {
                let hhd = self.slot.handles[robot].load(Ordering::Relaxed);
                hdMakeCurrentDevice(hhd);
                hdDisable(HD_FORCE_OUTPUT);
                hdDisableDevice(hhd);
            }
        }
    }
}

impl Drop for TouchPair {
    fn drop(&mut self) {
        self.stop_servo();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theta3_absolute_torques_map_to_relative_joints_in_mnm() {
        assert_eq!(
            to_hd_mnm(&[0.1, 0.2, 0.05], &[1.0; 3]),
            [100.0, 250.0, 50.0]
        );
        assert_eq!(
            to_hd_mnm(&[0.1, 0.0, 0.0], &[-1.0, 1.0, 1.0]),
            [-100.0, 0.0, 0.0]
        );
    }
}
