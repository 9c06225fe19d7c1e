//! A no-op implementation of the HD symbols of [`crate::hd`] (feature `stub`): devices open,
//! angles read zero, torques are dropped, and the "scheduler" is a thread calling the
//! scheduled callback every 1 ms. It exists so the real driver path compiles and links in
//! CI where OpenHaptics cannot be installed.

#![allow(non_snake_case, clippy::missing_safety_doc)]

use crate::hd::*;
use std::ffi::{c_char, c_ushort, c_void};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicUsize, Ordering};
use std::sync::Mutex;

static NEXT_HANDLE: AtomicU32 = AtomicU32::new(0);
static RUNNING: AtomicBool = AtomicBool::new(false);
/// The scheduled callback and its user pointer (as usize: raw pointers are not `Send`).
static CALLBACK: Mutex<Option<(unsafe extern "C" fn(*mut c_void) -> HDCallbackCode, usize)>> =
    Mutex::new(None);
static THREADS: AtomicUsize = AtomicUsize::new(0);

#[no_mangle]
pub extern "C" fn hdInitDevice(_name: *const c_char) -> HHD {
    NEXT_HANDLE.fetch_add(1, Ordering::Relaxed)
}
#[no_mangle]
pub extern "C" fn hdDisableDevice(_hhd: HHD) {}
#[no_mangle]
pub extern "C" fn hdMakeCurrentDevice(_hhd: HHD) {}
#[no_mangle]
pub extern "C" fn hdGetError() -> HDErrorInfo {
    HDErrorInfo {
        errorCode: HD_SUCCESS,
        internalErrorCode: 0,
        hHD: 0,
    }
}
#[no_mangle]
pub extern "C" fn hdEnable(_cap: HDenum) {}
#[no_mangle]
pub extern "C" fn hdDisable(_cap: HDenum) {}
#[no_mangle]
pub extern "C" fn hdBeginFrame(_hhd: HHD) {}
#[no_mangle]
pub extern "C" fn hdEndFrame(_hhd: HHD) {}
#[no_mangle]
pub unsafe extern "C" fn hdGetDoublev(_name: HDenum, value: *mut HDdouble) {
    for i in 0..3 {
        // SAFETY: the HD contract: `value` points to (at least) 3 doubles for these names.
        unsafe { value.add(i).write(0.0) };
    }
}
#[no_mangle]
pub extern "C" fn hdSetDoublev(_name: HDenum, _value: *const HDdouble) {}

#[no_mangle]
pub extern "C" fn hdScheduleAsynchronous(
    callback: HDSchedulerCallback,
    user: *mut c_void,
    _priority: c_ushort,
) -> HDSchedulerHandle {
    if let Ok(mut slot) = CALLBACK.lock() {
        *slot = callback.map(|f| (f, user as usize));
    }
    1
}
#[no_mangle]
pub extern "C" fn hdUnschedule(_handle: HDSchedulerHandle) {
    if let Ok(mut slot) = CALLBACK.lock() {
        *slot = None;
    }
}
#[no_mangle]
pub extern "C" fn hdStartScheduler() {
    if RUNNING.swap(true, Ordering::SeqCst) {
        return;
    }
    THREADS.fetch_add(1, Ordering::Relaxed);
    std::thread::spawn(|| {
        while RUNNING.load(Ordering::Relaxed) {
            let cb = CALLBACK.lock().ok().and_then(|s| *s);
            if let Some((f, user)) = cb {
                // SAFETY: the callback and its user pointer were registered together by the
                // driver, which keeps the pointee alive until it unschedules.
                if unsafe { f(user as *mut c_void) } == HD_CALLBACK_DONE {
                    hdUnschedule(1);
                }
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    });
}
#[no_mangle]
pub extern "C" fn hdStopScheduler() {
    RUNNING.store(false, Ordering::SeqCst);
}
