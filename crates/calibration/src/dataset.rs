//! From a loaded `tscal-dataset` sensor dataset to a [`CalibrationRun`].
//!
//! The loader has already checked the file (fields, finiteness, spots on the image, duplicate
//! positions); what remains is what only the calibration can refuse: a spot given as an image
//! rather than a centroid (extract centroids first), and an inclinometer reading the
//! instrument flagged as out of range in the inclinometer sweep or the verification.
//! Positions where the camera saw no spot are skipped and listed.

use std::path::{Path, PathBuf};

use tscal_dataset::{Position, SensorDataset, Spot};

use super::run::{
    CalibrationRun, ImagingObservation, InclinometerObservation, PositionId, SensorDesign,
    StatedAccuracy, Sweep, VerificationObservation,
};

/// Why a dataset cannot be calibrated as it stands.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The position's spot is a frame reference; the calibration works from centroids.
    #[error("{path}: {id}: the spot is an image ({file}); extract the centroids first")]
    SpotIsImage {
        /// The dataset file.
        path: PathBuf,
        /// The position.
        id: PositionId,
        /// The image file the position refers to instead of a centroid.
        file: String,
    },
    /// The inclinometer saturated (its out-of-range flag is set) where its reading is needed.
    #[error("{path}: {id}: the inclinometer reading is flagged out of range")]
    TiltOutOfRange {
        /// The dataset file.
        path: PathBuf,
        /// The position.
        id: PositionId,
    },
}

/// A run converted from a dataset, with the positions that had no spot.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedRun {
    /// The run's design, accuracies and observations, ready for
    /// [`calibrate`](crate::calibrate::calibrate).
    pub run: CalibrationRun,
    /// Imaging or verification positions where the camera saw no spot (skipped).
    pub no_spot: Vec<PositionId>,
}

/// Converts `dataset` (read from `path`, named in errors).
pub fn run_from_dataset(dataset: &SensorDataset, path: &Path) -> Result<LoadedRun, RunError> {
    let mut no_spot = Vec::new();
    let id_of = |sweep, index| PositionId { sweep, index };
    let centroid = |p: &Position, id: PositionId| match &p.spot {
        Spot::Centroid { u_px, v_px } => Ok(Some(tscal_core::camera::Pixel { u: *u_px, v: *v_px })),
        Spot::NoSpot => Ok(None),
        Spot::Image(image) => Err(RunError::SpotIsImage {
            path: path.to_owned(),
            id,
            file: image.file.clone(),
        }),
    };
    let tilt = |p: &Position, id: PositionId| {
        p.inclinometer.tilt().ok_or(RunError::TiltOutOfRange {
            path: path.to_owned(),
            id,
        })
    };

    let mut imaging = Vec::new();
    for (index, p) in dataset.runs.imaging.iter().enumerate() {
        let id = id_of(Sweep::Imaging, index);
        match centroid(p, id)? {
            Some(spot) => imaging.push(ImagingObservation {
                id,
                table: p.read.to_radians(),
                station: p.station.angles(),
                spot,
            }),
            None => no_spot.push(id),
        }
    }
    let inclinometer = dataset
        .runs
        .inclinometer
        .iter()
        .enumerate()
        .map(|(index, p)| {
            let id = id_of(Sweep::Inclinometer, index);
            Ok(InclinometerObservation {
                id,
                table: p.read.to_radians(),
                tilt: tilt(p, id)?,
            })
        })
        .collect::<Result<Vec<_>, RunError>>()?;
    let mut verification = Vec::new();
    for (index, p) in dataset.runs.verification.iter().enumerate() {
        let id = id_of(Sweep::Verification, index);
        match centroid(p, id)? {
            Some(spot) => verification.push(VerificationObservation {
                id,
                table: p.read.to_radians(),
                station: p.station.angles(),
                spot,
                tilt: tilt(p, id)?,
            }),
            None => no_spot.push(id),
        }
    }
    let s = &dataset.sensor;
    let a = &dataset.accuracies;
    let run = CalibrationRun {
        design: SensorDesign {
            focal_length_m: s.focal_length_mm * 1e-3,
            pixel_pitch_m: s.pixel_pitch_um * 1e-6,
            width_px: s.image_width_px,
            height_px: s.image_height_px,
            nominal_c_from_r: s.c_from_r_nominal(),
            nominal_c_from_i: s.c_from_r_nominal() * s.i_from_r_nominal().transpose(),
            inclinometer_range_rad: a.inclinometer_range_deg.to_radians(),
        },
        accuracy: StatedAccuracy {
            spot_sigma_px: a.spot_sigma_px,
            tilt_sigma_rad: a.inclinometer_sigma_rad(),
        },
        station_at_default: dataset.default_pose.station.angles(),
        imaging,
        inclinometer,
        verification,
    };
    Ok(LoadedRun { run, no_spot })
}
