#![no_main]

tscal_fuzz::fuzz_bytes!(tscal_ntheo::fuzzing::ntheo_files);
