#![no_std]
#![deny(missing_docs)]
// The only `unsafe` code is the x86-64 SIMD lanes of `camera::Unprojector::unproject_many`, behind
// the `simd` feature; without it none is allowed anywhere in the crate.
#![cfg_attr(feature = "simd", deny(unsafe_code))]
#![cfg_attr(not(feature = "simd"), forbid(unsafe_code))]
#![doc = include_str!("../README.md")]

// Lets test-support files shared with the integration tests name the crate `tscal_core`.
#[cfg(test)]
extern crate self as tscal_core;

pub mod calibration;
pub mod camera;
pub mod centroid;
pub mod inclinometer;
pub mod link;
pub mod pipeline;
pub mod so3;
pub mod station;
pub mod table;
pub mod wahba;
