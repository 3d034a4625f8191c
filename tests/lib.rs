//! End-to-end tests across the tscal crates live in `tests/tests/`; this library is empty.
