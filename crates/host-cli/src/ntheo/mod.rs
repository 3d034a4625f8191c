//! The non-orthogonal shaft laser theodolite (N-theodolite) measuring system ([W]).
