#![no_main]

tscal_fuzz::fuzz_bytes!(tscal_core::fuzzing::link_stream);
