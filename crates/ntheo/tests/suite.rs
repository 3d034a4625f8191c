//! The integration tests of `tscal-ntheo` as one test binary: each module is a file beside this one.
//! (One binary links the dependency tree once; a binary per file linked it once a file.)

mod bundle;
mod paper_sim;
