//! Calibration and verification of the total-station attitude sensor ([G] §3–4, DESIGN §4–5).
//!
//! - [`run`]: what a calibration needs (design, accuracies, the sweeps' observations);
//! - [`beam`]: the station's beam in the table's base frame, with the beam correction ([G] Eq. 11);
//! - [`imaging`], [`imaging_problem`]: the imaging model and its least-squares problem
//!   ([G] Eqs. 11–14);
//! - [`initial`]: the closed-form start (ideal intrinsics, φ and `c_from_r` by Procrustes);
//! - [`procrustes`]: the orthogonal Procrustes problem by SVD ([G] Eq. 20);
//! - [`inclinometer`]: `i_from_r` from the inclinometer sweep ([G] Eqs. 15–20);
//! - [`calibrate`]: the whole calibration ([G] §3, Eq. 21);
//! - [`verdict`], [`chi_square`]: the verdict over both fits and its χ² tests;
//! - [`accuracy`]: the attitude accuracy a calibration gives, predicted from its covariance and
//!   the stated noise, and the verification's judgement;
//! - [`provenance`]: who wrote a calibration file, when, from which data (SHA-256);
//! - [`dataset`]: a `tscal-dataset` file to a run;
//! - [`frames`]: spots given as frames or windows turned into the firmware's centroids;
//! - [`file`]: the calibration file and its conversion to the core's flash record;
//! - [`problem_file`]: the imaging problem written out for external solvers (bench/);
//! - [`verify`]: attitude against the table ([G] §4, DESIGN §5);
//! - [`report`]: the reports, as records and as text;
//! - [`rotation`]: rotation vectors of small rotations, robust to rounding;
//! - [`truth`]: a calibration against a simulation's truth.

#![warn(missing_docs)]

pub mod accuracy;
pub mod beam;
pub mod calibrate;
pub mod chi_square;
pub mod dataset;
pub mod file;
pub mod frames;
pub mod imaging;
pub mod imaging_problem;
pub mod inclinometer;
pub mod initial;
pub mod problem_file;
pub mod procrustes;
pub mod provenance;
pub mod report;
pub mod rotation;
pub mod run;
pub mod truth;
pub mod verdict;
pub mod verify;

#[cfg(test)]
mod false_alarms;
#[cfg(test)]
mod testbench;
