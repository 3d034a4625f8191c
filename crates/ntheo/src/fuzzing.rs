//! The check behind the `ntheo_files` fuzz target in `fuzz/` and the corpus test in
//! `tests/fuzz_corpus.rs`, kept here so that both run the same code. Not part of the API.
//!
//! It takes arbitrary bytes and panics only when a reader breaks a promise (a panic inside it,
//! or a file it read that its writer turns into one it refuses): a panic here is a finding,
//! never a refused input.

use std::path::Path;

use crate::files::{
    parse_aims, parse_cmm, parse_station, parse_system, write_station, write_system,
};

/// Every N-theodolite file parser on `bytes` (files are read as UTF-8): CMM data, station,
/// aims and system files. A station or system file read must write as one that reads back to
/// the same record; every refusal must format.
pub fn ntheo_files(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    let path = Path::new("fuzz.json");
    if let Err(e) = parse_cmm(text, path) {
        let _ = e.to_string();
    }
    if let Err(e) = parse_aims(text, path) {
        let _ = e.to_string();
    }
    match parse_station(text, path) {
        Ok(station) => {
            let written = write_station(&station);
            let again = parse_station(&written, path).unwrap_or_else(|e| {
                panic!("a written station file does not parse: {e}\n{written}")
            });
            assert_eq!(write_station(&again), written, "station file not stable");
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
    match parse_system(text, path) {
        Ok(system) => {
            let written = write_system(&system);
            let again = parse_system(&written, path)
                .unwrap_or_else(|e| panic!("a written system file does not parse: {e}\n{written}"));
            assert_eq!(write_system(&again), written, "system file not stable");
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
}
