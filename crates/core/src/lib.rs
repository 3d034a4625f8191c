#![no_std]
#![deny(unsafe_code, missing_docs)]
#![doc = include_str!("../README.md")]

// Lets test-support files shared with the integration tests name the crate `tscal_core`.
#[cfg(test)]
extern crate self as tscal_core;

pub mod calibration;
pub mod camera;
pub mod centroid;
#[doc(hidden)]
pub mod fuzzing;
pub mod inclinometer;
pub mod link;
pub mod pipeline;
pub mod so3;
pub mod station;
pub mod table;
pub mod wahba;
