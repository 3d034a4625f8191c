//! The non-orthogonal shaft laser theodolite (N-theodolite) measuring system ([W] = Wu et al.
//! 2016): two or more stations, each two rotary tables and a collimated laser with skewed axes,
//! calibrated intrinsically on a CMM and extrinsically with scale bars, then used to triangulate
//! points. Lengths in this module are millimetres (every name says `_mm`), angles radians.

#![warn(missing_docs)]

pub mod adjustment;
pub mod aims;
pub mod bundle;
pub mod circle;
pub mod files;
pub mod fit;
#[doc(hidden)]
pub mod fuzzing;
pub mod intrinsics;
pub mod line;
pub mod paper;
pub mod pose;
pub mod problem_file;
pub mod propagate;
pub mod relative;
pub mod station;
pub mod system;
pub mod triangulate;
