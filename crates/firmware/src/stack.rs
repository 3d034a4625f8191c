//! Stack high-water measurement by painting.
//!
//! [`paint`] fills the free stack (from the end of the static data, cortex-m-rt's `_stack_end`, up to
//! just below the caller's frame) with a pattern; [`high_water_bytes`] later finds the lowest word
//! that no longer holds it. The difference to the top of RAM (`_stack_start`, the reset stack
//! pointer) is the deepest the stack has been, including everything that ran before `paint`.
//! The image has no interrupt handlers, so nothing else uses the stack.
//!
//! A word of the stack that happens to hold exactly the pattern when it is deepest makes the
//! measurement short by one word at most per such word at the very bottom — negligible, and the
//! pattern is chosen to be an unlikely value (not a small integer, float or RAM address).
#![allow(unsafe_code)] // Raw access to RAM outside any Rust object is what this module is for.

/// The fill pattern.
const PAINT: u32 = 0xC5AC_CE55;

/// Bytes left unpainted below the stack pointer read in [`paint`], for its own spills.
const GUARD_BYTES: usize = 64;

unsafe extern "C" {
    /// Lowest address of the stack region (cortex-m-rt's link.x: end of `.bss`/`.uninit`).
    static _stack_end: u32;
    /// One past the highest address of the stack (the reset value of the stack pointer).
    static _stack_start: u32;
}

/// The stack region `[low, high)` as addresses.
fn region() -> (usize, usize) {
    (
        (&raw const _stack_end) as usize,
        (&raw const _stack_start) as usize,
    )
}

/// Fills the unused stack below the current frame with the pattern. Call once, early in `main`.
#[inline(never)]
pub fn paint() {
    let (low, _) = region();
    let sp = cortex_m::register::msp::read() as usize;
    let mut address = low;
    while address + 4 <= sp - GUARD_BYTES {
        // SAFETY: [low, sp − GUARD_BYTES) lies below every live stack frame (the stack grows down
        // and there are no interrupts) and above all static data (link.x puts `_stack_end` after
        // `.uninit`); no Rust object lives there, and the address is 4-aligned (link.x asserts
        // `_stack_end % 4 == 0`).
        unsafe { (address as *mut u32).write_volatile(PAINT) };
        address += 4;
    }
}

/// The deepest the stack has been since reset, in bytes (valid after [`paint`]).
pub fn high_water_bytes() -> usize {
    let (low, high) = region();
    let mut address = low;
    while address < high {
        // SAFETY: `address` is 4-aligned inside the RAM region of the stack, which is always
        // readable; a volatile read of a `u32` there has no other effect.
        if unsafe { (address as *const u32).read_volatile() } != PAINT {
            break;
        }
        address += 4;
    }
    high - address
}

/// The size of the whole stack region in bytes (RAM not taken by static data).
pub fn capacity_bytes() -> usize {
    let (low, high) = region();
    high - low
}
