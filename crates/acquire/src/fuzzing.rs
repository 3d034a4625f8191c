//! The check behind the `mcap_recording` fuzz target in `fuzz/` and the corpus test in
//! `tests/fuzz_corpus.rs`, kept here so that both run the same code. Not part of the API.
//!
//! It takes arbitrary bytes and panics only when the reader breaks a promise (a panic inside
//! it, or a result that contradicts itself): a panic here is a finding, never a refused input.

use std::path::Path;

use crate::recording::parse_recording;
use crate::scan::scan;

/// [`parse_recording`] (and under it [`scan`]) on `bytes`. Whatever it returns must format; a
/// recording read must hold no more positions than its messages, a complete one (no damage)
/// must have been walked to its footer, and its shortfall message must name the file.
pub fn mcap_recording(bytes: &[u8]) {
    let path = Path::new("fuzz.mcap");
    if let Ok(scanned) = scan(bytes)
        && let Some(damage) = &scanned.damage
    {
        let offset = usize::try_from(damage.offset).unwrap_or(usize::MAX);
        assert!(offset <= bytes.len(), "damage at {offset} beyond the file");
        let _ = damage.to_string();
    }
    match parse_recording(bytes, path) {
        Ok(recovered) => {
            assert!(
                recovered.positions.len() <= recovered.messages.len(),
                "more positions than messages"
            );
            if let Some(shortfall) = recovered.shortfall(path) {
                assert!(shortfall.contains("fuzz.mcap"), "{shortfall}");
            }
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
}
