#![no_main]

tscal_fuzz::fuzz_bytes!(tscal_core::fuzzing::calibration_blob);
