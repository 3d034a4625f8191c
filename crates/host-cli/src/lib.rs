//! The tscal host tool: estimation (Levenberg–Marquardt on faer), the sensor calibration and
//! verification, the N-theodolite system, acquisition runs and reports.

pub mod acquire;
pub mod cli;
pub mod lm;
pub mod ntheo;
pub mod report;
pub mod sensor;
