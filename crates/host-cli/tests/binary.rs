//! Running the `tscal` binary from the tests.

use std::process::{Command, Output};

/// Runs `tscal` with `args`.
pub fn tscal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tscal"))
        .args(args)
        .output()
        .expect("the tscal binary runs")
}

/// Runs `tscal` and asserts it succeeded (printing its stderr if not).
pub fn tscal_ok(args: &[&str]) -> Output {
    let out = tscal(args);
    assert!(
        out.status.success(),
        "tscal {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}
