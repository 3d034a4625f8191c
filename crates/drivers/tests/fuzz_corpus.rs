//! The fuzz targets' minimised corpora (`fuzz/corpus/`), run through the same checks as the
//! fuzzer, so that every test run covers them without one.

#[path = "../../../fuzz/corpus_check.rs"]
mod corpus_check;

use tscal_drivers::fuzzing;

#[test]
fn geocom_codec_corpus() {
    corpus_check::run("geocom_codec", fuzzing::geocom_lines);
}

#[test]
fn modbus_rtu_corpus() {
    corpus_check::run("modbus_rtu", fuzzing::modbus_frames);
}

#[test]
fn zaber_ascii_corpus() {
    corpus_check::run("zaber_ascii", fuzzing::zaber_lines);
}

#[test]
fn bwsensing_frame_corpus() {
    corpus_check::run("bwsensing_frame", fuzzing::bwsensing_frame);
}
