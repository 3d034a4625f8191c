//! tscal-dataset
