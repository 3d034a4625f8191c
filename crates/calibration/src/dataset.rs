//! From a loaded `tscal-dataset` sensor dataset to a [`CalibrationRun`].
//!
//! The loader has already checked the file (fields, finiteness, spots on the image, duplicate
//! positions); what remains is what only the calibration can refuse: a spot given as an image
//! rather than a centroid (extract centroids first). Readings that cannot be used are skipped
//! and listed with their reason: positions where the camera saw no spot (imaging and
//! verification) and inclinometer readings the instrument flagged as out of range
//! (inclinometer sweep and verification). Whether enough positions remain is the
//! calibration's to judge.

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
}

/// Why a position's reading was not used.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
#[non_exhaustive]
pub enum SkipReason {
    /// The camera saw no spot: the beam was off the sensor.
    NoSpot,
    /// The inclinometer saturated: its out-of-range flag is set.
    TiltOutOfRange,
    /// The spot cannot be back-projected with the calibration's intrinsics (beyond the
    /// distortion's invertible radius).
    SpotNotInvertible,
    /// The inclinometer reading gives no up vector (η, μ outside the model's domain).
    TiltNotUsable,
    /// The robust fit rejected the spot as a gross error: its residual, px, was above the
    /// rejection norm.
    Outlier {
        /// The residual's length, px.
        residual_px: f64,
    },
}

impl std::fmt::Display for SkipReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoSpot => write!(f, "no spot (beam off the sensor)"),
            Self::TiltOutOfRange => write!(f, "inclinometer flagged out of range"),
            Self::SpotNotInvertible => write!(f, "spot beyond the distortion's invertible radius"),
            Self::TiltNotUsable => write!(f, "inclinometer reading gives no up vector"),
            Self::Outlier { residual_px } => {
                write!(f, "rejected as a gross error ({residual_px:.2} px)")
            }
        }
    }
}

/// A position whose reading was not used, and why.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Skipped {
    /// The position.
    pub id: PositionId,
    /// Why.
    #[serde(flatten)]
    pub reason: SkipReason,
}

/// A run converted from a dataset, with the positions that were skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedRun {
    /// The run's design, accuracies and observations, ready for
    /// [`calibrate`](crate::calibrate::calibrate).
    pub run: CalibrationRun,
    /// Positions skipped (no spot, a flagged inclinometer reading), in sweep order.
    pub skipped: Vec<Skipped>,
}

impl LoadedRun {
    /// The skipped positions of one sweep.
    pub fn skipped_in(&self, sweep: Sweep) -> Vec<Skipped> {
        self.skipped
            .iter()
            .filter(|s| s.id.sweep == sweep)
            .copied()
            .collect()
    }
}

/// Converts `dataset` (read from `path`, named in errors).
pub fn run_from_dataset(dataset: &SensorDataset, path: &Path) -> Result<LoadedRun, RunError> {
    let mut skipped = Vec::new();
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
    let mut skip = |id, reason| skipped.push(Skipped { id, reason });

    let mut imaging = Vec::new();
    for (index, p) in dataset.runs.imaging.iter().enumerate() {
        let id = id_of(Sweep::Imaging, index);
        match centroid(p, id)? {
            Some(spot) => imaging.push(ImagingObservation {
                id,
                table: p.read.to_radians(),
                commanded: p.commanded.to_radians(),
                samples: p.samples,
                station: p.station.angles(),
                spot,
            }),
            None => skip(id, SkipReason::NoSpot),
        }
    }
    let mut inclinometer = Vec::new();
    for (index, p) in dataset.runs.inclinometer.iter().enumerate() {
        let id = id_of(Sweep::Inclinometer, index);
        match p.inclinometer.tilt() {
            Some(tilt) => inclinometer.push(InclinometerObservation {
                id,
                table: p.read.to_radians(),
                samples: p.samples,
                tilt,
            }),
            None => skip(id, SkipReason::TiltOutOfRange),
        }
    }
    let mut verification = Vec::new();
    for (index, p) in dataset.runs.verification.iter().enumerate() {
        let id = id_of(Sweep::Verification, index);
        match (centroid(p, id)?, p.inclinometer.tilt()) {
            (Some(spot), Some(tilt)) => verification.push(VerificationObservation {
                id,
                table: p.read.to_radians(),
                samples: p.samples,
                station: p.station.angles(),
                spot,
                tilt,
            }),
            (None, _) => skip(id, SkipReason::NoSpot),
            (Some(_), None) => skip(id, SkipReason::TiltOutOfRange),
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
            table_sigma_rad: a.table_angle_sigma_rad(),
            station_sigma_rad: a.station_angle_sigma_rad(),
        },
        station_at_default: dataset.default_pose.station.angles(),
        imaging,
        inclinometer,
        verification,
    };
    Ok(LoadedRun { run, skipped })
}
