//! What every fuzz target shares: the entry-point macro and an allocator that stops the run on
//! any single allocation over [`ALLOCATION_LIMIT`].
//!
//! libFuzzer's own `-malloc_limit_mb` needs a sanitizer's malloc hooks; the targets are built
//! with `-s none`, so the limit is enforced here instead (libFuzzer's `-rss_limit_mb` works
//! without a sanitizer and still applies).

use std::io::Write as _;

pub use libfuzzer_sys;

#[path = "../allocation_hook.rs"]
mod allocation_hook;

/// The largest single allocation a target may make, bytes (1 GiB).
pub const ALLOCATION_LIMIT: usize = 1 << 30;

/// Aborts (a crash for libFuzzer, which saves the input) on a request over the limit.
fn check(size: usize) {
    if size > ALLOCATION_LIMIT {
        // Unbuffered and allocation-free: safe to call from inside the allocator.
        let _ = std::io::stderr().write_all(b"==tscal-fuzz== single allocation over 1 GiB\n");
        std::process::abort();
    }
}

#[global_allocator]
static ALLOCATOR: allocation_hook::Hooked = allocation_hook::Hooked(check);

/// A fuzz target that hands the input bytes to `$check`, one of the crates' `fuzzing::*`
/// functions (the same ones the corpus tests run).
#[macro_export]
macro_rules! fuzz_bytes {
    ($check:path) => {
        $crate::libfuzzer_sys::fuzz_target!(|bytes: &[u8]| $check(bytes));
    };
}
