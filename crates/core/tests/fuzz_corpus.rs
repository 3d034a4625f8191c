//! The fuzz targets' minimised corpora (`fuzz/corpus/`), run through the same checks as the
//! fuzzer, so that every test run covers them without one.

#[path = "../../../fuzz/corpus_check.rs"]
mod corpus_check;

#[test]
fn calibration_blob_corpus() {
    corpus_check::run("calibration_blob", tscal_core::fuzzing::calibration_blob);
}

#[test]
fn link_decoder_corpus() {
    corpus_check::run("link_decoder", tscal_core::fuzzing::link_stream);
}
