#![no_std]
#![deny(unsafe_code, missing_docs)]
#![doc = include_str!("../README.md")]

pub mod camera;
