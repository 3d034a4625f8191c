//! The calibration file: JSON, `format = "tscal-sensor-calibration"`, `version = 2` (version 1
//! files, without provenance, verdict and covariance, still read).
//!
//! It holds what the sensor needs (intrinsics, `c_from_i`, the observation σ that set the Wahba
//! weights, the inclinometer's range — exactly the core's flash record, see
//! [`CalibrationFile::to_core`]) and what ties it to the bench it was calibrated on
//! (`c_from_r`, `i_from_r`, φ, Hz₀; used by the verification), each parameter with its σ, and a
//! summary of the fit. Units are in the field names; rotations are written row by row
//! (`a_from_b[row][column]`). `tscal-calibration` writes it from a calibration.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tscal_core::calibration::{
    CalibrationError as CoreRecordError, ObservationSigmas, SensorCalibration as CoreCalibration,
};

use crate::error::FileError;
use crate::intrinsics::IntrinsicsRecord;
use crate::io::VersionedFile;
use crate::rotation::RotationRows;

/// The `format` field of a calibration file.
pub const CALIBRATION_FORMAT: &str = "tscal-sensor-calibration";
/// The version this build writes.
pub const CALIBRATION_VERSION: u32 = 2;
/// The oldest version this build reads.
pub const CALIBRATION_OLDEST_VERSION: u32 = 1;

/// Smallest observation σ written to the file, rad: noise-free (simulated) data would give 0,
/// which the sensor's weighting `p ∝ 1/σ²` cannot use.
pub const MIN_OBSERVATION_SIGMA_RAD: f64 = 1e-12;

/// The calibration file (see the module's doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// Always [`CALIBRATION_FORMAT`].
    pub format: String,
    /// Always [`CALIBRATION_VERSION`].
    pub version: u32,
    /// The dataset it was calibrated from.
    pub source: String,
    /// The sensor's serial number (0 when the dataset does not say).
    pub sensor_id: u32,
    /// Camera intrinsics ([G] Eqs. 1–3).
    pub intrinsics: IntrinsicsRecord,
    /// Their standard deviations.
    pub intrinsics_sigma: IntrinsicsRecord,
    /// Inclinometer to camera ([G] Eq. 21).
    pub c_from_i: RotationRows,
    /// σ of `c_from_i`'s left rotation vector, degrees per axis.
    pub c_from_i_sigma_deg: [f64; 3],
    /// The beam direction's σ (one axis), rad: the spot residual σ over the scale factor.
    pub beam_sigma_rad: f64,
    /// The up direction's σ (one axis), rad: the inclinometer residual σ.
    pub up_sigma_rad: f64,
    /// The inclinometer's range ±, degrees.
    pub inclinometer_range_deg: f64,
    /// The bench link.
    pub bench: BenchRecord,
    /// How the fit went.
    pub fit: FitSummary,
    /// Who wrote the file, when, from which data (absent in version 1 files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
    /// The calibration's verdict (absent in version 1 files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verdict: Option<VerdictRecord>,
    /// The covariance of the calibrated parameters the attitude depends on (absent in version 1
    /// files): what the verification's predicted limits come from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<CovarianceRecord>,
}

/// Who wrote a calibration file, when, from which data.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The tool and its version (`tscal 0.1.0`).
    pub tool: String,
    /// When it was written, UTC, RFC 3339 (`2026-12-21T21:30:00Z`).
    pub written_utc: String,
    /// The dataset's path as given to the tool.
    pub dataset: String,
    /// SHA-256 of the dataset file's bytes, lowercase hex.
    pub dataset_sha256: String,
}

/// A calibration's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VerdictKind {
    /// Both fits are consistent with the stated noise and no cause of a bad fit was found.
    Good,
    /// A cause was found; the file was written only because the user asked (`--force`).
    BadFit,
}

/// The verdict as the file records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VerdictRecord {
    /// Good or bad fit.
    pub verdict: VerdictKind,
    /// The causes of a bad fit, one sentence each.
    pub causes: Vec<String>,
    /// The warnings, one sentence each.
    pub warnings: Vec<String>,
}

/// A covariance as standard deviations and a correlation matrix, with the parameters' names
/// (units in the names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CovarianceRecord {
    /// The parameters, in order, with their units (`phi_rad`, `ax_px`, `k1`, …).
    pub names: Vec<String>,
    /// Their standard deviations.
    pub sigma: Vec<f64>,
    /// Their correlation matrix, row by row.
    pub correlation: Vec<Vec<f64>>,
}

impl CovarianceRecord {
    /// Whether the sizes agree, the σ are finite and ≥ 0 and the correlations finite in [−1, 1].
    pub fn is_consistent(&self) -> bool {
        let n = self.names.len();
        self.sigma.len() == n
            && self.sigma.iter().all(|s| s.is_finite() && *s >= 0.0)
            && self.correlation.len() == n
            && self.correlation.iter().all(|row| {
                row.len() == n && row.iter().all(|c| c.is_finite() && c.abs() <= 1.0 + 1e-9)
            })
    }
}

/// How the sensor sat on the bench during the calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchRecord {
    /// Table internal frame to camera.
    pub c_from_r: RotationRows,
    /// σ of its left rotation vector, degrees per axis.
    pub c_from_r_sigma_deg: [f64; 3],
    /// Table internal frame to inclinometer.
    pub i_from_r: RotationRows,
    /// σ of its left rotation vector, degrees per axis.
    pub i_from_r_sigma_deg: [f64; 3],
    /// The beam's yaw φ in `base` at the default pose, degrees ([G] Eq. 11).
    pub phi_deg: f64,
    /// Its σ, degrees.
    pub phi_sigma_deg: f64,
    /// The station's Hz at the default pose, degrees.
    pub hz0_deg: f64,
}

/// A summary of the fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitSummary {
    /// RMS spot residual distance, px.
    pub spot_rms_px: f64,
    /// RMS spot residual angle, degrees.
    pub spot_rms_deg: f64,
    /// RMS inclinometer residual angle, degrees.
    pub inclinometer_rms_deg: f64,
    /// Imaging positions used.
    pub imaging_positions_used: usize,
    /// Imaging positions rejected as gross errors (indices in the imaging run).
    pub imaging_rejected: Vec<usize>,
    /// Inclinometer positions used.
    pub inclinometer_positions: usize,
}

impl VersionedFile for CalibrationFile {
    const FORMAT: &'static str = CALIBRATION_FORMAT;
    const VERSION: u32 = CALIBRATION_VERSION;
    const OLDEST_VERSION: u32 = CALIBRATION_OLDEST_VERSION;

    /// The record must be one the sensor can use ([`CalibrationFile::to_core`]), and a
    /// covariance must be consistent.
    fn check(&self, path: &Path) -> Result<(), FileError> {
        if let Some(covariance) = &self.covariance
            && !covariance.is_consistent()
        {
            return Err(FileError::invalid(
                path,
                "covariance",
                "names, sigma and correlation must have the same size, σ ≥ 0, |correlation| ≤ 1"
                    .to_owned(),
            ));
        }
        self.to_core()
            .map(|_| ())
            .map_err(|e| FileError::invalid(path, "(record)", e.to_string()))
    }
}

impl CalibrationFile {
    /// The core's flash record ([`CoreCalibration::encode`] writes its blob).
    pub fn to_core(&self) -> Result<CoreCalibration, CoreRecordError> {
        CoreCalibration::new(
            self.sensor_id,
            self.intrinsics.to_intrinsics(),
            self.c_from_i.to_matrix(),
            ObservationSigmas {
                beam: self.beam_sigma_rad,
                up: self.up_sigma_rad,
            },
            self.inclinometer_range_deg.to_radians(),
        )
    }
}
