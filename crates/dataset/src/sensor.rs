//! The sensor dataset: one rotary-table calibration run of the attitude sensor (\[G\] §3–4).
//!
//! The in-memory types are the file's: angles in degrees, named with their unit. Each record
//! has accessors that return the core's types in radians and metres, which is what the
//! calibration should use.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use tscal_core::camera::{Intrinsics, Pixel};
use tscal_core::inclinometer::{Inclinometer, Tilt};
use tscal_core::station::StationAngles;
use tscal_core::table::TableAngles;

use crate::rotation::RotationRows;

/// The `format` field of a sensor dataset file.
pub const SENSOR_DATASET_FORMAT: &str = "tscal-sensor-dataset";
/// The version of the sensor dataset format this crate reads and writes.
pub const SENSOR_DATASET_VERSION: u32 = 1;

const ARCSEC_TO_RAD: f64 = core::f64::consts::PI / (180.0 * 3600.0);

/// A whole sensor calibration dataset (`tscal-sensor-dataset`, version 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorDataset {
    /// Always [`SENSOR_DATASET_FORMAT`].
    pub format: String,
    /// Always [`SENSOR_DATASET_VERSION`].
    pub version: u32,
    /// Free text: which tool or bench wrote the file (e.g. `tscal-sim seed 42`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// The sensor's nominal design: what the calibration starts from.
    pub sensor: SensorDesign,
    /// The instruments' stated accuracies (1 σ).
    pub accuracies: StatedAccuracies,
    /// The reading at the table's default pose α = β = γ = 0: its station reading gives Hz₀,
    /// the reference of the beam correction δφ = Hz − Hz₀ (DESIGN §4) and of θ₀ = φ − Hz₀
    /// (DESIGN §5).
    pub default_pose: Position,
    /// The three runs of \[G\] §4.
    pub runs: Runs,
}

impl SensorDataset {
    /// An empty dataset of the current format and version for a sensor, to fill run by run.
    pub fn new(sensor: SensorDesign, accuracies: StatedAccuracies, default_pose: Position) -> Self {
        Self {
            format: SENSOR_DATASET_FORMAT.to_owned(),
            version: SENSOR_DATASET_VERSION,
            source: None,
            sensor,
            accuracies,
            default_pose,
            runs: Runs::default(),
        }
    }
}

/// The three runs of a calibration: every position is a full record of all instruments.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Runs {
    /// The imaging sweep (\[G\] §3.2, §4: α −15…15°, β −12…12°, γ = 0, 2° steps).
    pub imaging: Vec<Position>,
    /// The inclinometer sweep (\[G\] §3.3, §4: α = 0, β and γ −10…10°, 5° steps).
    pub inclinometer: Vec<Position>,
    /// The verification positions (\[G\] §4: 27 random positions).
    pub verification: Vec<Position>,
}

/// The sensor's nominal design (\[G\] §4, Table 1 "ideal value").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorDesign {
    /// Image width, px (columns).
    pub image_width_px: u32,
    /// Image height, px (rows).
    pub image_height_px: u32,
    /// Pixel pitch, µm (square pixels).
    pub pixel_pitch_um: f64,
    /// Design focal length of the converging lens, mm.
    pub focal_length_mm: f64,
    /// The nominal mounting `c_from_r` of DESIGN §2 (`[[0,1,0],[0,0,1],[1,0,0]]` in \[G\]).
    pub c_from_r_nominal: RotationRows,
    /// The nominal mounting of the inclinometer on the table, `i_from_r` (≈ I in \[G\]).
    pub i_from_r_nominal: RotationRows,
}

impl SensorDesign {
    /// The ideal intrinsics of this design (\[G\] Table 1: focal length / pixel pitch, half the
    /// pixel counts, no distortion).
    pub fn ideal_intrinsics(&self) -> Intrinsics {
        Intrinsics::ideal(
            self.focal_length_mm * 1e-3,
            self.pixel_pitch_um * 1e-6,
            self.image_width_px,
            self.image_height_px,
        )
    }

    /// The nominal `c_from_r` as a matrix.
    pub fn c_from_r_nominal(&self) -> Matrix3<f64> {
        self.c_from_r_nominal.to_matrix()
    }

    /// The nominal `i_from_r` as a matrix.
    pub fn i_from_r_nominal(&self) -> Matrix3<f64> {
        self.i_from_r_nominal.to_matrix()
    }

    /// Whether a centroid lies on the sensor. Pixel centres are at integer coordinates, so the
    /// sensor covers `−0.5 ≤ u ≤ width − 0.5` and `−0.5 ≤ v ≤ height − 0.5`.
    pub fn contains(&self, pixel: Pixel) -> bool {
        let inside = |x: f64, n: u32| (-0.5..=f64::from(n) - 0.5).contains(&x);
        inside(pixel.u, self.image_width_px) && inside(pixel.v, self.image_height_px)
    }
}

/// The instruments' stated accuracies, one standard deviation each. A value of 0 means the
/// data are noise-free (simulated); a calibration weighting by 1/σ² must guard against it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatedAccuracies {
    /// The table's angle readings (each axis), arcsec.
    pub table_angle_sigma_arcsec: f64,
    /// The station's Hz and V readings, arcsec.
    pub station_angle_sigma_arcsec: f64,
    /// The station's distance, constant part, mm.
    pub station_distance_sigma_mm: f64,
    /// The station's distance, part proportional to the distance, ppm.
    pub station_distance_sigma_ppm: f64,
    /// The inclinometer's readings (each axis), degrees.
    pub inclinometer_sigma_deg: f64,
    /// The inclinometer's range ±, degrees (\[G\] §4: 15°).
    pub inclinometer_range_deg: f64,
    /// The spot centroid (each axis), px.
    pub spot_sigma_px: f64,
}

impl StatedAccuracies {
    /// The table's angle σ, rad.
    pub fn table_angle_sigma_rad(&self) -> f64 {
        self.table_angle_sigma_arcsec * ARCSEC_TO_RAD
    }

    /// The station's angle σ, rad.
    pub fn station_angle_sigma_rad(&self) -> f64 {
        self.station_angle_sigma_arcsec * ARCSEC_TO_RAD
    }

    /// The inclinometer's σ, rad.
    pub fn inclinometer_sigma_rad(&self) -> f64 {
        self.inclinometer_sigma_deg.to_radians()
    }

    /// The inclinometer model with the stated range.
    pub fn inclinometer(&self) -> Inclinometer {
        Inclinometer {
            range_rad: self.inclinometer_range_deg.to_radians(),
        }
    }
}

/// One table position and everything the instruments read there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Position {
    /// The position's number, unique within its run.
    pub id: u32,
    /// The angles the table was commanded to.
    pub commanded: TableAnglesDeg,
    /// The angles the table's encoders read once settled: the reference the calibration uses.
    pub read: TableAnglesDeg,
    /// The total station's reading, locked on the prism.
    pub station: StationReading,
    /// What the camera saw.
    pub spot: Spot,
    /// The inclinometer's reading.
    pub inclinometer: InclinometerReading,
    /// How many readings of each instrument the position's values average (≥ 1; absent in the
    /// file means 1). The stated accuracies are per reading, so the σ of this position's values
    /// is the stated σ / √samples.
    #[serde(default = "one_sample", skip_serializing_if = "is_one_sample")]
    pub samples: u32,
}

fn one_sample() -> u32 {
    1
}

// serde's `skip_serializing_if` passes a reference.
#[allow(clippy::trivially_copy_pass_by_ref)]
fn is_one_sample(samples: &u32) -> bool {
    *samples == 1
}

impl Position {
    /// `√samples`: the factor by which this position's σ is below the stated per-reading σ.
    pub fn sigma_divisor(&self) -> f64 {
        f64::from(self.samples.max(1)).sqrt()
    }
}

/// Table angles (or yaw, pitch, roll) in degrees: α about the vertical axis, β about the
/// middle frame's axis, γ about the roll axis (\[G\] Eq. 10).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableAnglesDeg {
    /// Horizontal rotation α, degrees.
    pub alpha_deg: f64,
    /// Vertical rotation β, degrees.
    pub beta_deg: f64,
    /// Roll rotation γ, degrees.
    pub gamma_deg: f64,
}

impl TableAnglesDeg {
    /// The angles in radians.
    pub fn to_radians(&self) -> TableAngles {
        TableAngles {
            alpha: self.alpha_deg.to_radians(),
            beta: self.beta_deg.to_radians(),
            gamma: self.gamma_deg.to_radians(),
        }
    }

    /// The angles of a radian record, in degrees.
    pub fn from_radians(angles: &TableAngles) -> Self {
        Self {
            alpha_deg: angles.alpha.to_degrees(),
            beta_deg: angles.beta.to_degrees(),
            gamma_deg: angles.gamma.to_degrees(),
        }
    }

    /// The three values with their field names, for validation and messages.
    pub(crate) fn fields(&self) -> [(&'static str, f64); 3] {
        [
            ("alpha_deg", self.alpha_deg),
            ("beta_deg", self.beta_deg),
            ("gamma_deg", self.gamma_deg),
        ]
    }
}

/// A total station's reading locked on the prism (Leica TS15 style): Hz clockwise in
/// [0°, 360°), V the zenith angle in [0°, 180°], slope distance to the reflection centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationReading {
    /// Horizontal direction, degrees, [0, 360).
    pub hz_deg: f64,
    /// Zenith angle, degrees, [0, 180] (90° = level).
    pub v_deg: f64,
    /// Slope distance to the prism's reflection centre, m.
    pub slope_distance_m: f64,
}

impl StationReading {
    /// The angles in radians.
    pub fn angles(&self) -> StationAngles {
        StationAngles {
            hz: self.hz_deg.to_radians(),
            v: self.v_deg.to_radians(),
        }
    }
}

/// What the camera saw at a position.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Spot {
    /// The spot's measured (distorted) centroid, px; pixel centres at integer coordinates.
    Centroid {
        /// Column coordinate, px.
        u_px: f64,
        /// Row coordinate, px.
        v_px: f64,
    },
    /// A frame (or window of one) to extract the centroid from.
    Image(ImageRef),
    /// The camera saw no spot: the beam is outside the field of view.
    #[serde(rename = "none")]
    NoSpot,
}

impl Spot {
    /// The centroid, if this record holds one.
    pub fn centroid(&self) -> Option<Pixel> {
        match self {
            Spot::Centroid { u_px, v_px } => Some(Pixel { u: *u_px, v: *v_px }),
            Spot::Image(_) | Spot::NoSpot => None,
        }
    }
}

/// A reference to a grey-level frame file holding the spot (see [`crate::frame`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageRef {
    /// Path relative to the dataset file's directory, `/`-separated; `.pgm` or `.png`.
    pub file: String,
    /// Column of the window's first pixel in the full frame, px (0 for a full frame).
    pub origin_u_px: u32,
    /// Row of the window's first pixel in the full frame, px (0 for a full frame).
    pub origin_v_px: u32,
    /// Significant bits per pixel: 8 or 12.
    pub bit_depth: u8,
}

/// A biaxial inclinometer's reading (\[G\] Eq. 4). When the tilt exceeds the range the
/// instrument saturates: it reports the range limit on the saturated axis and raises its
/// out-of-range flag, and the reading must not be used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InclinometerReading {
    /// Inclination η of the x axis to the horizontal plane, degrees.
    pub eta_deg: f64,
    /// Inclination μ of the y axis to the horizontal plane, degrees.
    pub mu_deg: f64,
    /// The instrument's out-of-range flag.
    pub out_of_range: bool,
}

impl InclinometerReading {
    /// The tilt in radians, or `None` when the instrument reported out of range.
    pub fn tilt(&self) -> Option<Tilt> {
        (!self.out_of_range).then(|| Tilt {
            eta: self.eta_deg.to_radians(),
            mu: self.mu_deg.to_radians(),
        })
    }
}
