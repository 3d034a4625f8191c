//! Runs a fuzz target's committed corpus through its check without a fuzzer, for the crates'
//! normal test suites (`crates/*/tests/fuzz_corpus.rs` include this file).

use std::path::PathBuf;

/// Feeds every file of `fuzz/corpus/<target>/` to `check` (the function the fuzz target calls);
/// fails naming the file whose check panics, and fails on an empty or missing corpus.
pub fn run(target: &str, check: fn(&[u8])) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    let entries = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.map(|e| e.path()))
        .collect::<Result<Vec<_>, _>>()
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let mut inputs = 0;
    for path in entries.iter().filter(|path| path.is_file()) {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if std::panic::catch_unwind(|| check(&bytes)).is_err() {
            panic!("{target}: {} fails the fuzz check", path.display());
        }
        inputs += 1;
    }
    assert!(inputs > 0, "{}: no corpus inputs", dir.display());
}
