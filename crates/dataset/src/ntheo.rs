//! The N-theodolite file formats ([W]; JSON, documented in `docs/ntheo.md`): CMM data, station
//! (intrinsics) files, aim/angle files, system (calibrated extrinsics) files and simulation truth.
//! Every file has a `format` name and a `version`; every field names its unit (lengths in mm).
//!
//! These are the records as written; `tscal-ntheo` turns them into its model types, checking
//! what they mean (unit directions, rotations, σ, bar ends) with the field's path.

use serde::{Deserialize, Serialize};

use crate::io::VersionedFile;

/// Format name of a CMM file.
pub const CMM_FORMAT: &str = "tscal-ntheo-cmm";
/// Format name of a station file.
pub const STATION_FORMAT: &str = "tscal-ntheo-station";
/// Format name of an aims (angles) file.
pub const AIMS_FORMAT: &str = "tscal-ntheo-aims";
/// Format name of a system file.
pub const SYSTEM_FORMAT: &str = "tscal-ntheo-system";
/// Format name of a simulation truth file.
pub const TRUTH_FORMAT: &str = "tscal-ntheo-sim-truth";
/// The version every N-theodolite format is at.
pub const VERSION: u32 = 1;

/// One CMM probing of a bead while a table turns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TracePoint {
    /// The table's angle reading at this probing, degrees.
    pub angle_deg: f64,
    /// Bead centre x, mm (CMM frame).
    pub x_mm: f64,
    /// Bead centre y, mm.
    pub y_mm: f64,
    /// Bead centre z, mm.
    pub z_mm: f64,
}

/// One CMM probing of the laser spot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpotPoint {
    /// x, mm (CMM frame).
    pub x_mm: f64,
    /// y, mm.
    pub y_mm: f64,
    /// z, mm.
    pub z_mm: f64,
}

/// `tscal-ntheo-cmm` v1: the CMM measurements of one station at its calibration pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CmmFile {
    /// `"tscal-ntheo-cmm"`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// Name of the station.
    pub station: String,
    /// The bead on the vertical table, probed as that table turns (horizontal table at 0).
    pub vertical_trace: Vec<TracePoint>,
    /// The bead on the horizontal table, probed as that table turns (vertical table at 0).
    pub horizontal_trace: Vec<TracePoint>,
    /// Laser spots along the beam at θ = φ = 0, listed from the laser outward.
    pub beam_spots: Vec<SpotPoint>,
}

/// A line in a file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineRecord {
    /// A point on the line, mm.
    pub point_mm: [f64; 3],
    /// Its direction: a unit vector (within 1e-3; renormalised on reading).
    pub direction: [f64; 3],
}

/// How a station's table readings become the model angles: `θ = horizontal_sign ·
/// (horizontal_deg − horizontal_zero_deg)`, likewise φ from the vertical reading. The default is
/// the identity (readings are the model angles).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReadingConvention {
    /// +1 or −1.
    pub horizontal_sign: f64,
    /// Horizontal reading at the calibration pose, degrees.
    pub horizontal_zero_deg: f64,
    /// +1 or −1.
    pub vertical_sign: f64,
    /// Vertical reading at the calibration pose, degrees.
    pub vertical_zero_deg: f64,
}

impl Default for ReadingConvention {
    fn default() -> Self {
        Self {
            horizontal_sign: 1.0,
            horizontal_zero_deg: 0.0,
            vertical_sign: 1.0,
            vertical_zero_deg: 0.0,
        }
    }
}

/// The body of a station file (also embedded in system files).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationRecord {
    /// Name of the station.
    pub name: String,
    /// Vertical axis.
    pub vertical: LineRecord,
    /// Horizontal axis at θ = 0.
    pub horizontal: LineRecord,
    /// Sight axis (laser, propagation direction) at θ = φ = 0.
    pub sight: LineRecord,
    /// Optional 18×18 covariance of the intrinsics in the order vertical point, vertical
    /// direction, horizontal point, horizontal direction, sight point, sight direction
    /// (mm², mm, unitless²), as 18 rows.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<Vec<Vec<f64>>>,
    /// Optional conversion of table readings to model angles (default: the identity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub readings: Option<ReadingConvention>,
}

/// `tscal-ntheo-station` v1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationFile {
    /// `"tscal-ntheo-station"`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// The station.
    #[serde(flatten)]
    pub station: StationRecord,
}

/// A pair of table readings, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AimReading {
    /// The vertical-axis table's reading (the horizontal angle), degrees.
    pub horizontal_deg: f64,
    /// The horizontal-axis table's reading (the vertical angle), degrees.
    pub vertical_deg: f64,
}

/// A target in an aims file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetRecord {
    /// Unique name.
    pub name: String,
    /// One entry per station (in the file's `stations` order), `null` where it did not aim.
    pub aims: Vec<Option<AimReading>>,
}

/// A scale bar (or, in a measurement, a length to report) between two named targets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BarRecord {
    /// Names of the two end targets.
    pub ends: [String; 2],
    /// Certified length, mm (required for calibration; in a measurement, the nominal length to
    /// compare with).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_mm: Option<f64>,
    /// 1σ of the certified length, mm (default 0.001).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_mm: Option<f64>,
    /// A length measured elsewhere (another instrument, a paper's table), mm, printed beside
    /// this tool's by `measure`; not used in any computation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_mm: Option<f64>,
}

/// A reading of an aims file that differs from its source (a misprint in a published table, a
/// typing slip found later): the file holds the value used, this record the value as printed and
/// why it was changed, so that a report can name every correction it relies on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorrectionRecord {
    /// The target's name.
    pub target: String,
    /// The station's name (one of the file's `stations`).
    pub station: String,
    /// `"horizontal_deg"` or `"vertical_deg"`.
    pub field: String,
    /// The value as the source printed it, degrees.
    pub printed: f64,
    /// Why the file's value is used instead.
    pub why: String,
}

/// `tscal-ntheo-aims` v1: targets with each station's readings, and bars between them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AimsFile {
    /// `"tscal-ntheo-aims"`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// Names of the stations, in the order of every target's `aims`.
    pub stations: Vec<String>,
    /// 1σ of a table reading, degrees (default 0.005, [W]'s table accuracy).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_sigma_deg: Option<f64>,
    /// The targets.
    pub targets: Vec<TargetRecord>,
    /// Bars (calibration) or lengths to report (measurement).
    #[serde(default)]
    pub bars: Vec<BarRecord>,
    /// Readings changed from their source, with the printed value and the reason.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub corrections: Vec<CorrectionRecord>,
}

/// A station of a system file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemStationRecord {
    /// Intrinsics.
    pub intrinsics: StationRecord,
    /// `first_from_station` rotation, 3 rows (the R of [W] Eq. 10 for the right station).
    pub rotation_first_from_station: [[f64; 3]; 3],
    /// The station frame's origin in the first station's frame (T of [W] Eq. 10), mm.
    pub translation_mm: [f64; 3],
    /// Optional 6×6 covariance of the pose in its tangent space `[δω (rad), δT (mm)]`,
    /// `R ← Exp(δω) R`, as 6 rows (rad², rad·mm, mm²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_covariance: Option<Vec<Vec<f64>>>,
}

/// `tscal-ntheo-system` v1: a calibrated measuring system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemFile {
    /// `"tscal-ntheo-system"`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// 1σ of a table reading, degrees.
    pub angle_sigma_deg: f64,
    /// The stations; the first defines the frame (its rotation is the identity).
    pub stations: Vec<SystemStationRecord>,
    /// Optional joint covariance of the poses of stations 1, 2, … (the first station's pose is
    /// the frame and has none), 6(N − 1) rows of 6(N − 1), each station's tangent
    /// `[δω (rad), δT (mm)]` in turn. The poses are estimated together, so with three or more
    /// stations their errors are correlated; the off-diagonal blocks hold that. When given, a
    /// station's own `pose_covariance` must be absent or equal to its diagonal block.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_pose_covariance: Option<Vec<Vec<f64>>>,
}

/// A true pose in a truth file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthPose {
    /// Station name.
    pub station: String,
    /// `first_from_station`, 3 rows.
    pub rotation_first_from_station: [[f64; 3]; 3],
    /// Translation, mm.
    pub translation_mm: [f64; 3],
}

/// A true target position.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthPoint {
    /// Target name.
    pub name: String,
    /// Position in the first station's frame, mm.
    pub x_mm: [f64; 3],
}

/// `tscal-ntheo-sim-truth` v1: what a simulation used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthFile {
    /// `"tscal-ntheo-sim-truth"`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// The noise σ used, degrees.
    pub angle_sigma_deg: f64,
    /// The seed.
    pub seed: u64,
    /// True poses.
    pub poses: Vec<TruthPose>,
    /// True target positions (calibration and validation).
    pub points: Vec<TruthPoint>,
}

macro_rules! versioned {
    ($($file:ty => $format:expr),* $(,)?) => {
        $(impl VersionedFile for $file {
            const FORMAT: &'static str = $format;
            const VERSION: u32 = VERSION;
        })*
    };
}

versioned! {
    CmmFile => CMM_FORMAT,
    StationFile => STATION_FORMAT,
    AimsFile => AIMS_FORMAT,
    SystemFile => SYSTEM_FORMAT,
    TruthFile => TRUTH_FORMAT,
}
