//! The fuzz targets' minimised corpora (`fuzz/corpus/`), run through the same checks as the
//! fuzzer, so that every test run covers them without one.

#[path = "../../../fuzz/corpus_check.rs"]
mod corpus_check;

use tscal_dataset::fuzzing;

#[test]
fn sensor_json_corpus() {
    corpus_check::run("sensor_json", fuzzing::sensor_json);
}

#[test]
fn frame_pgm_corpus() {
    corpus_check::run("frame_pgm", fuzzing::pgm_frame);
}

#[test]
fn frame_png_corpus() {
    corpus_check::run("frame_png", fuzzing::png_frame);
}

#[test]
fn calibration_json_corpus() {
    corpus_check::run("calibration_json", fuzzing::calibration_json);
}
