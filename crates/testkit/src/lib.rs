//! Switches shared by the tscal test suites (a dev-dependency only).
//!
//! `cargo test --workspace` runs a quick default: the property tests that feed random bytes to a
//! parser, and the Monte-Carlo checks over many seeds, run a twentieth of their cases. The full
//! run, for a release or after touching a parser or an estimator:
//!
//! ```sh
//! TSCAL_FULL_TESTS=1 cargo test --workspace -- --include-ignored
//! ```
#![warn(missing_docs)]

/// The environment variable that asks for the full run (any value but empty or `0`).
pub const FULL_TESTS_VAR: &str = "TSCAL_FULL_TESTS";

/// Whether the full run was asked for.
pub fn full() -> bool {
    std::env::var_os(FULL_TESTS_VAR).is_some_and(|v| !v.is_empty() && v != "0")
}

/// The number of cases of a heavy test: `full_cases` in the full run, else a twentieth of it
/// (at least 64, at most `full_cases`).
pub fn cases(full_cases: u32) -> u32 {
    if full() {
        full_cases
    } else {
        (full_cases / 20).max(64).min(full_cases)
    }
}
