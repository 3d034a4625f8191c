//! The tscal host tool: the command line over the host libraries — `tscal-calibration` (the
//! sensor calibration and verification), `tscal-ntheo` (the N-theodolite system),
//! `tscal-acquire` (acquisition runs) and `tscal-lm` (the least-squares solver) — with its
//! printing, figures and progress.

pub mod cli;
pub mod output;
pub mod report;
