//! The integration tests of `tscal-sim` as one test binary: each module is a file beside this one.
//! (One binary links the dependency tree once; a binary per file linked it once a file.)

mod common;
#[cfg(unix)]
mod pty;

mod fixtures;
mod geometry;
mod instruments;
mod noise;
mod noise_free;
mod physics;
mod real_instruments;
mod rendered_spot;
