//! tscal-drivers
