//! The subset of the OpenHaptics HD API (`HD/hd.h`, `HD/hdDefines.h`, `HD/hdScheduler.h`)
//! the Touch driver uses, declared from the vendor's public documentation. Nothing here is
//! called unless a backend feature is on: `openhaptics` links the real `libHD`, `stub`
//! links [`crate::stub`]. Check every value against your installed headers before the first
//! power-on (the checklist in docs/hardware.md).

// The C names, as in the vendor's headers.
#![allow(
    non_camel_case_types,
    non_snake_case,
    dead_code,
    clippy::upper_case_acronyms
)]

use std::ffi::{c_char, c_int, c_uint, c_ulong, c_ushort, c_void};

/// Device handle.
pub type HHD = c_uint;
/// Parameter / capability name.
pub type HDenum = c_uint;
/// Error code.
pub type HDerror = c_uint;
/// `double`.
pub type HDdouble = f64;
/// Scheduler callback handle.
pub type HDSchedulerHandle = c_ulong;
/// What a scheduler callback returns.
pub type HDCallbackCode = c_uint;
/// A scheduler callback (`HDCALLBACK` is the C calling convention on Linux).
pub type HDSchedulerCallback = Option<unsafe extern "C" fn(user: *mut c_void) -> HDCallbackCode>;

/// `hdGetError()`'s record.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HDErrorInfo {
    /// `HD_SUCCESS` or an error.
    pub errorCode: HDerror,
    /// The driver's own code.
    pub internalErrorCode: c_int,
    /// The device it concerns.
    pub hHD: HHD,
}

/// No error.
pub const HD_SUCCESS: HDerror = 0x0000;
/// The handle of a failed `hdInitDevice`.
pub const HD_INVALID_HANDLE: HHD = 0xFFFF_FFFF;
/// Run the callback again at the next servo tick.
pub const HD_CALLBACK_CONTINUE: HDCallbackCode = 1;
/// Unschedule the callback.
pub const HD_CALLBACK_DONE: HDCallbackCode = 0;
/// `hdEnable`: motors on.
pub const HD_FORCE_OUTPUT: HDenum = 0x4000;
/// Joint angles θ1..θ3 (base, shoulder, elbow), rad, 3 doubles.
pub const HD_CURRENT_JOINT_ANGLES: HDenum = 0x2100;
/// Gimbal angles, rad, 3 doubles (the stylus; not used by this 3-DOF controller).
pub const HD_CURRENT_GIMBAL_ANGLES: HDenum = 0x2150;
/// Joint torque command, **mN·m**, 3 doubles (base, shoulder, elbow).
pub const HD_CURRENT_JOINT_TORQUE: HDenum = 0x2703;
/// Scheduler priority of a servo-loop callback.
pub const HD_DEFAULT_SCHEDULER_PRIORITY: c_ushort = 0x7FFF;

#[cfg_attr(feature = "openhaptics", link(name = "HD"))]
extern "C" {
    /// Opens a device by its configured name (`Touch Setup`), or the default with NULL.
    pub fn hdInitDevice(name: *const c_char) -> HHD;
    /// Closes a device.
    pub fn hdDisableDevice(hhd: HHD);
    /// Makes `hhd` the device later calls apply to.
    pub fn hdMakeCurrentDevice(hhd: HHD);
    /// The oldest error on the stack (`errorCode == HD_SUCCESS` if none).
    pub fn hdGetError() -> HDErrorInfo;
    /// Enables a capability of the current device (`HD_FORCE_OUTPUT`).
    pub fn hdEnable(cap: HDenum);
    /// Disables it.
    pub fn hdDisable(cap: HDenum);
    /// Starts the servo-loop thread (1 kHz).
    pub fn hdStartScheduler();
    /// Stops it.
    pub fn hdStopScheduler();
    /// Runs `callback` in the servo thread at every tick until it returns DONE.
    pub fn hdScheduleAsynchronous(
        callback: HDSchedulerCallback,
        user: *mut c_void,
        priority: c_ushort,
    ) -> HDSchedulerHandle;
    /// Removes a scheduled callback.
    pub fn hdUnschedule(handle: HDSchedulerHandle);
    /// Opens a frame on `hhd`: state reads are consistent within it, writes are sent at its end.
    pub fn hdBeginFrame(hhd: HHD);
    /// Closes the frame (torques go to the amplifiers here).
    pub fn hdEndFrame(hhd: HHD);
    /// Reads a parameter of the current device.
    pub fn hdGetDoublev(name: HDenum, value: *mut HDdouble);
    /// Writes a parameter of the current device.
    pub fn hdSetDoublev(name: HDenum, value: *const HDdouble);
}
