//! The integration tests of `tscal` as one test binary: each module is a file beside this one.
//! (One binary links the dependency tree once; a binary per file linked it once a file.)

mod binary;

mod acquire_cli;
mod acquire_end_to_end;
mod cli_sensor;
mod ntheo_cli;
