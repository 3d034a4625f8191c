#![no_std]
#![deny(unsafe_code, missing_docs)]
#![doc = include_str!("../README.md")]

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
