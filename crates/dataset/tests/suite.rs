//! The integration tests of `tscal-dataset` as one test binary: each module is a file beside this one.
//! (One binary links the dependency tree once; a binary per file linked it once a file.)

mod frame;
mod fuzz_corpus;
mod sensor_dataset;
