//! What a calibration needs from a rotary-table run: the sensor's nominal design, the stated
//! accuracies, and the observations of the imaging and inclinometer sweeps ([G] §3.2–3.3).
//!
//! These are the calibration's own records, in radians and pixels; the dataset loader
//! (`tscal-dataset`) checks files and converts them (see `super::dataset`).

use nalgebra::Matrix3;
use tscal_core::camera::{Intrinsics, Pixel};
use tscal_core::inclinometer::Tilt;
use tscal_core::station::StationAngles;
use tscal_core::table::TableAngles;

/// Where an observation came from, for error messages and reports: the sweep and the position's
/// index in it (0-based, as in the dataset file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub struct PositionId {
    /// Which sweep of the run.
    pub sweep: Sweep,
    /// Index of the position in that sweep, 0-based.
    pub index: usize,
}

/// The three sweeps of a run ([G] §3.2, §3.3, §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Sweep {
    /// α and β varied, γ = 0: the imaging calibration.
    Imaging,
    /// β and γ varied, α = 0: the inclinometer calibration.
    Inclinometer,
    /// Random positions: the verification.
    Verification,
}

impl std::fmt::Display for PositionId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let sweep = match self.sweep {
            Sweep::Imaging => "imaging",
            Sweep::Inclinometer => "inclinometer",
            Sweep::Verification => "verification",
        };
        write!(f, "{sweep} position {}", self.index)
    }
}

/// The sensor's nominal design, from which the calibration starts ([G] §4, Table 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorDesign {
    /// Focal length of the converging lens, m.
    pub focal_length_m: f64,
    /// Pixel pitch, m.
    pub pixel_pitch_m: f64,
    /// Image width, px.
    pub width_px: u32,
    /// Image height, px.
    pub height_px: u32,
    /// Nominal mounting of the camera on the table's internal frame, `c_from_r`.
    pub nominal_c_from_r: Matrix3<f64>,
    /// Nominal `c_from_i` from the sensor's construction ([G] Table 1, "ideal value").
    pub nominal_c_from_i: Matrix3<f64>,
    /// The inclinometer's range, rad (±15° in [G]).
    pub inclinometer_range_rad: f64,
}

impl SensorDesign {
    /// The intrinsics the design implies ([G] Table 1's ideal values).
    pub fn ideal_intrinsics(&self) -> Intrinsics {
        Intrinsics::ideal(
            self.focal_length_m,
            self.pixel_pitch_m,
            self.width_px,
            self.height_px,
        )
    }
}

/// The instruments' stated accuracies (one standard deviation of one reading; a position that
/// averages n readings has σ/√n, see [`sigma_divisor`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatedAccuracy {
    /// Spot centroid, px per axis.
    pub spot_sigma_px: f64,
    /// Inclinometer, rad per axis.
    pub tilt_sigma_rad: f64,
    /// The table's angle readings, rad per axis.
    pub table_sigma_rad: f64,
    /// The station's Hz and V, rad.
    pub station_sigma_rad: f64,
}

/// `√samples`: a position averaging `samples` readings has the stated σ divided by this.
pub fn sigma_divisor(samples: u32) -> f64 {
    f64::from(samples.max(1)).sqrt()
}

/// One position of the imaging sweep: the table's reading, the station's reading, the spot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImagingObservation {
    /// The position it was measured at (sweep and index), for messages and reports.
    pub id: PositionId,
    /// The table's angle reading (γ = 0 in this sweep), rad.
    pub table: TableAngles,
    /// The angles the table was commanded to, rad (what the sweep meant to vary).
    pub commanded: TableAngles,
    /// How many readings the position's values average (≥ 1).
    pub samples: u32,
    /// The station's reading while locked on the prism, rad.
    pub station: StationAngles,
    /// The measured (distorted) spot centroid, px.
    pub spot: Pixel,
}

/// One position of the inclinometer sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InclinometerObservation {
    /// The position it was measured at (sweep and index), for messages and reports.
    pub id: PositionId,
    /// The table's angle reading (α = 0 in this sweep), rad.
    pub table: TableAngles,
    /// How many readings the position's values average (≥ 1).
    pub samples: u32,
    /// The inclinometer's reading, rad.
    pub tilt: Tilt,
}

/// One verification position: everything the sensor and the station report, and the table's
/// reading as the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerificationObservation {
    /// The position it was measured at (sweep and index), for messages and reports.
    pub id: PositionId,
    /// The table's angle reading: the reference attitude, rad.
    pub table: TableAngles,
    /// How many readings the position's values average (≥ 1).
    pub samples: u32,
    /// The station's reading, rad.
    pub station: StationAngles,
    /// The measured spot centroid, px.
    pub spot: Pixel,
    /// The inclinometer's reading, rad.
    pub tilt: Tilt,
}

/// A calibration run, ready for [`super::calibrate::calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationRun {
    /// The sensor's nominal design.
    pub design: SensorDesign,
    /// The instruments' stated accuracies.
    pub accuracy: StatedAccuracy,
    /// The station's reading at the table's default pose α = β = γ = 0 (Hz₀), rad.
    pub station_at_default: StationAngles,
    /// The imaging sweep ([G] §3.2).
    pub imaging: Vec<ImagingObservation>,
    /// The inclinometer sweep ([G] §3.3).
    pub inclinometer: Vec<InclinometerObservation>,
    /// The verification positions ([G] §4); may be empty.
    pub verification: Vec<VerificationObservation>,
}
