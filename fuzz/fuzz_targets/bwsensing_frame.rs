#![no_main]

tscal_fuzz::fuzz_bytes!(tscal_drivers::fuzzing::bwsensing_frame);
