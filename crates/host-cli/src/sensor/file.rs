//! The calibration file: JSON, `format = "tscal-sensor-calibration"`, `version = 1`.
//!
//! It holds what the sensor needs (intrinsics, `c_from_i`, the observation σ that set the Wahba
//! weights, the inclinometer's range — exactly the core's flash record, see
//! [`CalibrationFile::to_core`]) and what ties it to the bench it was calibrated on
//! (`c_from_r`, `i_from_r`, φ, Hz₀; used by the verification), each parameter with its σ, and a
//! summary of the fit. Units are in the field names; rotations are written row by row
//! (`a_from_b[row][column]`).

use std::path::{Path, PathBuf};

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use tscal_core::calibration::{
    CalibrationError as CoreRecordError, ObservationSigmas, SensorCalibration as CoreCalibration,
};
use tscal_core::camera::Intrinsics;
use tscal_dataset::RotationRows;

use super::calibrate::{Calibration, CalibrationParams};
use super::verify::BenchLink;

/// The `format` field of a calibration file.
pub const CALIBRATION_FORMAT: &str = "tscal-sensor-calibration";
/// The version this build reads and writes.
pub const CALIBRATION_VERSION: u32 = 1;

/// Smallest observation σ written to the file, rad: noise-free (simulated) data would give 0,
/// which the sensor's weighting `p ∝ 1/σ²` cannot use.
const MIN_OBSERVATION_SIGMA_RAD: f64 = 1e-12;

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
}

/// The six intrinsics with their units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsRecord {
    /// Scale factor along u, px.
    pub ax_px: f64,
    /// Scale factor along v, px.
    pub ay_px: f64,
    /// Principal point column, px.
    pub u0_px: f64,
    /// Principal point row, px.
    pub v0_px: f64,
    /// First radial distortion coefficient.
    pub k1: f64,
    /// Second radial distortion coefficient.
    pub k2: f64,
}

impl IntrinsicsRecord {
    fn from_array(p: [f64; 6]) -> Self {
        let [ax_px, ay_px, u0_px, v0_px, k1, k2] = p;
        Self {
            ax_px,
            ay_px,
            u0_px,
            v0_px,
            k1,
            k2,
        }
    }

    /// The core's intrinsics.
    pub fn to_intrinsics(&self) -> Intrinsics {
        Intrinsics::from_array([
            self.ax_px, self.ay_px, self.u0_px, self.v0_px, self.k1, self.k2,
        ])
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

/// Why a calibration file cannot be read or used.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationFileError {
    /// The file cannot be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS's reason.
        source: std::io::Error,
    },
    /// Not JSON, or a field is missing or malformed.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's reason, with line and column.
        source: serde_json::Error,
    },
    /// Another kind of file, or another version of this one.
    #[error(
        "{path}: format {found_format:?} version {found_version}, expected {CALIBRATION_FORMAT:?} version {CALIBRATION_VERSION}"
    )]
    WrongFormat {
        /// The file.
        path: PathBuf,
        /// Its `format`.
        found_format: String,
        /// Its `version`.
        found_version: u32,
    },
    /// The record is not a valid sensor calibration (non-finite, not a rotation, …).
    #[error("{path}: {source}")]
    InvalidRecord {
        /// The file.
        path: PathBuf,
        /// The core's reason.
        source: CoreRecordError,
    },
}

fn rotation_sigma_deg(covariance: &Matrix3<f64>) -> [f64; 3] {
    core::array::from_fn(|i| covariance[(i, i)].sqrt().to_degrees())
}

impl CalibrationFile {
    /// The file for a calibration of the dataset at `source`.
    pub fn new(calibration: &Calibration, source: &str, sensor_id: u32) -> Self {
        let p: &CalibrationParams = &calibration.params;
        let imaging = &calibration.imaging;
        let sd = &imaging.covariance.std_dev;
        let rotation_cov = |offset: usize| {
            Matrix3::from_fn(|j, k| imaging.covariance.matrix[(offset + j, offset + k)])
        };
        let mean_scale = 0.5 * (p.intrinsics.ax + p.intrinsics.ay);
        let used = imaging.residuals.iter().filter(|r| !r.rejected).count();
        Self {
            format: CALIBRATION_FORMAT.to_owned(),
            version: CALIBRATION_VERSION,
            source: source.to_owned(),
            sensor_id,
            intrinsics: IntrinsicsRecord::from_array(p.intrinsics.to_array()),
            intrinsics_sigma: IntrinsicsRecord::from_array(core::array::from_fn(|i| sd[4 + i])),
            c_from_i: RotationRows::from_matrix(&p.c_from_i),
            c_from_i_sigma_deg: rotation_sigma_deg(&calibration.c_from_i_covariance),
            beam_sigma_rad: (imaging.covariance.s2.sqrt() / mean_scale)
                .max(MIN_OBSERVATION_SIGMA_RAD),
            up_sigma_rad: calibration
                .inclinometer
                .rms_axis_rad
                .max(MIN_OBSERVATION_SIGMA_RAD),
            inclinometer_range_deg: calibration.inclinometer_range_rad.to_degrees(),
            bench: BenchRecord {
                c_from_r: RotationRows::from_matrix(&p.c_from_r),
                c_from_r_sigma_deg: rotation_sigma_deg(&rotation_cov(1)),
                i_from_r: RotationRows::from_matrix(&p.i_from_r),
                i_from_r_sigma_deg: rotation_sigma_deg(&calibration.inclinometer.covariance),
                phi_deg: p.phi_rad.to_degrees(),
                phi_sigma_deg: sd[0].to_degrees(),
                hz0_deg: p.hz0_rad.to_degrees(),
            },
            fit: FitSummary {
                spot_rms_px: imaging.rms_px,
                spot_rms_deg: imaging.rms_angle_rad.to_degrees(),
                inclinometer_rms_deg: calibration.inclinometer.rms_angle_rad.to_degrees(),
                imaging_positions_used: used,
                imaging_rejected: imaging
                    .residuals
                    .iter()
                    .filter(|r| r.rejected)
                    .map(|r| r.id.index)
                    .collect(),
                inclinometer_positions: calibration.inclinometer.residuals.len(),
            },
        }
    }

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

    /// The bench link of the calibration: `c_from_r` and θ₀ = φ − Hz₀ (DESIGN §5).
    pub fn bench_link(&self) -> BenchLink {
        BenchLink {
            c_from_r: self.bench.c_from_r.to_matrix(),
            theta0_rad: (self.bench.phi_deg - self.bench.hz0_deg).to_radians(),
        }
    }

    /// Reads and checks a calibration file.
    pub fn load(path: &Path) -> Result<Self, CalibrationFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationFileError::Io {
            path: path.to_owned(),
            source,
        })?;
        let file: Self =
            serde_json::from_str(&text).map_err(|source| CalibrationFileError::Json {
                path: path.to_owned(),
                source,
            })?;
        if file.format != CALIBRATION_FORMAT || file.version != CALIBRATION_VERSION {
            return Err(CalibrationFileError::WrongFormat {
                path: path.to_owned(),
                found_format: file.format,
                found_version: file.version,
            });
        }
        file.to_core()
            .map_err(|source| CalibrationFileError::InvalidRecord {
                path: path.to_owned(),
                source,
            })?;
        Ok(file)
    }

    /// Writes the file as pretty JSON.
    pub fn save(&self, path: &Path) -> Result<(), CalibrationFileError> {
        std::fs::write(path, tscal_dataset::to_pretty_json(self)).map_err(|source| {
            CalibrationFileError::Io {
                path: path.to_owned(),
                source,
            }
        })
    }
}
