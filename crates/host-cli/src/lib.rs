//! The tscal host tool library.
