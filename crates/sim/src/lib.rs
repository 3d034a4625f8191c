//! tscal-sim
