//! The checks behind the fuzz targets in `fuzz/` and the corpus tests in `tests/fuzz_corpus.rs`,
//! kept here so that both run the same code. Not part of the API.
//!
//! Each function takes arbitrary bytes and panics only when a reader breaks a promise (a panic
//! inside it, or a value read that does not survive its writer): a panic here is a finding,
//! never a rejected input.

use std::fmt::Debug;
use std::path::Path;

use serde::Serialize;

use crate::calibration::CalibrationFile;
use crate::frame::GreyFrame;
use crate::{FileError, parse_file, parse_sensor_dataset, parse_sensor_truth, to_pretty_json};

/// The name the parsers put in their errors.
const PATH: &str = "fuzz.json";

/// [`parse_sensor_dataset`] and [`parse_sensor_truth`] on `bytes` (files are read as UTF-8, so
/// other bytes never reach them). A file that parses must write as JSON that parses to the same
/// record and writes identically; a refused one must have an error that formats.
pub fn sensor_json(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    round_trip(text, parse_sensor_dataset);
    round_trip(text, parse_sensor_truth);
}

/// The calibration file's parser ([`CalibrationFile`] through [`parse_file`]) on `bytes`. A
/// file that parses must write as JSON that parses to the same record and writes identically,
/// and its sensor record must encode as a flash blob that decodes to the same record.
pub fn calibration_json(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    round_trip(text, parse_file::<CalibrationFile>);
    if let Ok(file) = parse_file::<CalibrationFile>(text, Path::new(PATH)) {
        // `check` passed, so the record is one the sensor can use.
        let record = file
            .to_core()
            .unwrap_or_else(|e| panic!("a checked calibration has no sensor record: {e}"));
        let blob = record.encode();
        let decoded = tscal_core::calibration::SensorCalibration::decode(&blob)
            .unwrap_or_else(|e| panic!("an encoded blob does not decode: {e:?}"));
        assert_eq!(decoded.encode(), blob, "blob changed through decoding");
    }
}

fn round_trip<T: PartialEq + Serialize + Debug>(
    text: &str,
    parse: fn(&str, &Path) -> Result<T, FileError>,
) {
    let path = Path::new(PATH);
    match parse(text, path) {
        Ok(record) => {
            let written = to_pretty_json(&record);
            let again = parse(&written, path)
                .unwrap_or_else(|e| panic!("a written file does not parse: {e}\n{written}"));
            assert_eq!(again, record, "record changed through JSON");
            assert_eq!(to_pretty_json(&again), written, "JSON not stable");
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
}

/// [`GreyFrame::decode_pgm`] at both bit depths. A frame read must encode as a PGM that reads
/// back to the same frame, and as a PNG that does too.
pub fn pgm_frame(bytes: &[u8]) {
    for bit_depth in [8, 12] {
        if let Ok(frame) = GreyFrame::decode_pgm(bytes, bit_depth) {
            let again = GreyFrame::decode_pgm(&frame.encode_pgm(), bit_depth)
                .unwrap_or_else(|e| panic!("an encoded PGM does not decode: {e}"));
            assert_eq!(again, frame, "frame changed through PGM");
            assert_png_round_trip(&frame);
        }
    }
}

/// [`GreyFrame::decode_png`] at both bit depths. A frame read must encode as a PNG that reads
/// back to the same frame, and as a PGM that does too.
pub fn png_frame(bytes: &[u8]) {
    for bit_depth in [8, 12] {
        if let Ok(frame) = GreyFrame::decode_png(bytes, bit_depth) {
            assert_png_round_trip(&frame);
            let again = GreyFrame::decode_pgm(&frame.encode_pgm(), bit_depth)
                .unwrap_or_else(|e| panic!("an encoded PGM does not decode: {e}"));
            assert_eq!(again, frame, "frame changed through PGM");
        }
    }
}

fn assert_png_round_trip(frame: &GreyFrame) {
    let png = frame
        .encode_png()
        .unwrap_or_else(|e| panic!("a decoded frame does not encode as PNG: {e}"));
    let again = GreyFrame::decode_png(&png, frame.bit_depth())
        .unwrap_or_else(|e| panic!("an encoded PNG does not decode: {e}"));
    assert_eq!(again, *frame, "frame changed through PNG");
}
