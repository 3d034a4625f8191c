#![no_main]

tscal_fuzz::fuzz_bytes!(tscal_drivers::fuzzing::zaber_lines);
