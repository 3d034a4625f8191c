//! The integration tests of `tscal-core` as one test binary: each module is a file beside this one.
//! (One binary links the dependency tree once; a binary per file linked it once a file.)

mod camera;
mod centroid;
mod fuzz_corpus;
mod pipeline;
mod table;
mod wahba;
