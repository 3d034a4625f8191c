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
/// the same record, to within a few units in the last place of 1 (each read normalises the
/// axis directions and re-orthonormalises the rotations, which moves their last digits); every
/// refusal must format.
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
            assert_same_numbers(&write_station(&again), &written, "station");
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
            assert_same_numbers(&write_system(&again), &written, "system");
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
}

/// Two JSON texts with the same structure, strings and booleans, and numbers equal to within
/// 1e-15 of the larger of their magnitude and 1 (about 4.5 units in the last place of 1: the
/// unit directions and rotation entries are bounded by 1).
fn assert_same_numbers(a: &str, b: &str, what: &str) {
    fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
        use serde_json::Value;
        match (a, b) {
            (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
                (Some(x), Some(y)) => (x - y).abs() <= 1e-15 * x.abs().max(y.abs()).max(1.0),
                _ => x == y,
            },
            (Value::Array(x), Value::Array(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same(x, y))
            }
            (Value::Object(x), Value::Object(y)) => {
                x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
            }
            _ => a == b,
        }
    }
    let parse = |text: &str| {
        serde_json::from_str::<serde_json::Value>(text)
            .unwrap_or_else(|e| panic!("a written {what} file is not JSON: {e}"))
    };
    assert!(
        same(&parse(a), &parse(b)),
        "{what} file changed through writing:\n{a}\n{b}"
    );
}
