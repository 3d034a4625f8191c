//! A global allocator that shows every request's size to a hook before the system allocator
//! serves it: the fuzz targets stop on oversized requests with it, and the frame decoders'
//! allocation test (`crates/dataset/tests/frame_allocation.rs`) records the largest one.

use std::alloc::{GlobalAlloc, Layout, System};

/// The system allocator behind a hook that sees each requested size (new or grown). The hook
/// runs inside the allocator: it must not allocate.
pub struct Hooked(pub fn(usize));

// SAFETY: every method forwards to `System` with the caller's arguments unchanged; the hook
// only sees the size.
#[allow(unsafe_code, reason = "a GlobalAlloc impl is unsafe by definition")]
unsafe impl GlobalAlloc for Hooked {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        (self.0)(layout.size());
        // SAFETY: forwarded unchanged (see the impl).
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        (self.0)(layout.size());
        // SAFETY: forwarded unchanged (see the impl).
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        (self.0)(new_size);
        // SAFETY: forwarded unchanged (see the impl).
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged (see the impl).
        unsafe { System.dealloc(ptr, layout) }
    }
}
