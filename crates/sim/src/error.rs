//! Why a simulation could not be run or written.

use std::path::PathBuf;

/// Why a simulation failed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A configuration value that no physical bench can have.
    #[error("configuration field `{field}`: {why}")]
    Config {
        /// The field.
        field: &'static str,
        /// What is wrong.
        why: &'static str,
    },
    /// The configured geometry breaks the bench (the beam misses the camera, the station
    /// stands at the prism, …).
    #[error("impossible bench geometry: {0}")]
    Geometry(&'static str),
    /// No random verification position put the spot on the sensor within the attempts allowed:
    /// the ranges are too wide for the field of view.
    #[error("no verification position with the spot on the sensor after {attempts} draws")]
    NoVerificationPosition {
        /// Draws tried.
        attempts: u32,
    },
    /// Writing the dataset or truth failed.
    #[error(transparent)]
    Dataset(#[from] tscal_dataset::FileError),
    /// Writing a frame failed.
    #[error("{}: {source}", path.display())]
    Frame {
        /// The frame's file.
        path: PathBuf,
        /// What went wrong.
        source: tscal_dataset::frame::FrameError,
    },
    /// Creating the output directory failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The directory.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
}
