//! The integration tests of `tscal-drivers` as one test binary: each module is a file beside this one.
//! (One binary links the dependency tree once; a binary per file linked it once a file.)

mod common;

mod fuzz_corpus;
mod geocom;
mod geocom_stations;
mod inclinometer;
mod sensor_link;
mod table;
mod transience;
