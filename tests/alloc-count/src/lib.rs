//! One counting global allocator for the allocation tests of every realtime loop (the
//! controller's and the driver kit's): a test binary installs [`Counting`] as its global
//! allocator, marks the threads it wants watched, and opens a window around the cycles it
//! checks. An allocation (or reallocation) counts when it happens on a watched thread while the
//! window is open; frees never count.
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: alloc_count::Counting = alloc_count::Counting;
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// The counting allocator: [`System`] plus a counter.
pub struct Counting;

thread_local! {
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}
static WINDOW: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

#[inline]
fn counts() -> bool {
    WINDOW.load(Ordering::Relaxed) && WATCHED.try_with(|w| w.get()).unwrap_or(false)
}

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is an atomic
// and the thread-local flag is read with `try_with`, so counting never allocates or panics.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counts() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counts() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Watches (or stops watching) the calling thread.
pub fn watch_this_thread(watched: bool) {
    WATCHED.with(|w| w.set(watched));
}

/// Sets the count to zero and opens the window.
pub fn open() {
    ALLOCATIONS.store(0, Ordering::SeqCst);
    WINDOW.store(true, Ordering::SeqCst);
}

/// Closes the window; returns the allocations counted since [`open`].
pub fn close() -> u64 {
    WINDOW.store(false, Ordering::SeqCst);
    ALLOCATIONS.load(Ordering::SeqCst)
}

/// Runs `f` on the calling thread, watched, and returns what it allocated.
pub fn counted<R>(f: impl FnOnce() -> R) -> (R, u64) {
    watch_this_thread(true);
    open();
    let r = f();
    let n = close();
    watch_this_thread(false);
    (r, n)
}
