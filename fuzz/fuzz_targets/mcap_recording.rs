#![no_main]

tscal_fuzz::fuzz_bytes!(tscal_acquire::fuzzing::mcap_recording);
