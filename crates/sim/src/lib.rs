//! Physically faithful simulations of the calibration bench with known truth, and virtual
//! instruments that speak the drivers' protocols.
//!
//! The sensor bench of \[G\] §3–4 (DESIGN §2, §4): a levelled three-axis rotary table, a levelled
//! total station locked on the prism, the attitude sensor on the table's internal frame with its
//! prism off the rotation centre. [`simulate()`] runs the paper's three runs and returns the
//! dataset, its truth and any rendered frames; [`Bench`] measures one position at a time.
//! [`ntheo`] simulates the N-theodolite system of \[W\] §V A.
//!
//! Deterministic: the same configuration and seed give byte-identical files on any machine
//! (ChaCha20 streams, `libm` for every transcendental function, shortest round-trip floats).

#![warn(missing_docs)]

pub mod bench;
pub mod config;
pub mod error;
pub mod instruments;
pub mod mounting;
pub mod noise;
pub mod ntheo;
pub mod render;
pub mod scene;
pub mod simulate;

pub use bench::{Bench, Measurement, NoiseLevels};
pub use config::{Grid, ImageFormat, RenderConfig, RunsConfig, SimConfig};
pub use error::SimError;
pub use scene::{Observation, Scene};
pub use simulate::{Simulation, simulate};
