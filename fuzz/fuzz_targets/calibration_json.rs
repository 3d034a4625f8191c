#![no_main]

tscal_fuzz::fuzz_bytes!(tscal_dataset::fuzzing::calibration_json);
