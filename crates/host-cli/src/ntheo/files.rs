//! The N-theodolite file formats (JSON; documented in `docs/ntheo.md`): CMM data, station
//! (intrinsics) files, aim/angle files, system (calibrated extrinsics) files and simulation truth.
//! Every file has a `format` name and a `version`; every field names its unit.
//!
//! Parsing is two steps: serde into the `*File` structs (syntax, with line and column), then
//! conversion to the model types (meaning, with the field's path).

use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use super::aims::{AimSet, Bar, Target};
use super::line::{Line, LineError};
use super::pose::Pose;
use super::station::{Angles, INTRINSIC_COUNT, Station};
use super::system::{IntrinsicsCovariance, MeasuringSystem, SystemStation};

/// Format names.
pub const CMM_FORMAT: &str = "tscal-ntheo-cmm";
/// Format name of a station file.
pub const STATION_FORMAT: &str = "tscal-ntheo-station";
/// Format name of an aims (angles) file.
pub const AIMS_FORMAT: &str = "tscal-ntheo-aims";
/// Format name of a system file.
pub const SYSTEM_FORMAT: &str = "tscal-ntheo-system";
/// Format name of a simulation truth file.
pub const TRUTH_FORMAT: &str = "tscal-ntheo-sim-truth";
/// The version every format is at.
pub const VERSION: u32 = 1;

/// A file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The text is not JSON of the expected shape (a missing or misspelt field, a string where a
    /// number belongs); serde's message names the line and column.
    #[error("{what}: {source}")]
    Syntax {
        /// Which file kind was being read.
        what: &'static str,
        /// serde's error, with line and column.
        source: serde_json::Error,
    },
    /// The `format` field names another kind of file (e.g. a station file given as aims).
    #[error("{what}: format is {found:?}, expected {expected:?}")]
    WrongFormat {
        /// Which file kind was being read.
        what: &'static str,
        /// The format found.
        found: String,
        /// The format expected.
        expected: &'static str,
    },
    /// The file is of a newer (or unknown) version than this tool reads.
    #[error("{what}: version {found} is not supported (this tool reads version {VERSION})")]
    WrongVersion {
        /// Which file kind.
        what: &'static str,
        /// The version found.
        found: u32,
    },
    /// A line in the file is unusable (zero or non-unit direction, non-finite number).
    #[error("{field}: {source}")]
    BadLine {
        /// Path of the field, e.g. `sight.direction`.
        field: String,
        /// Why.
        source: LineError,
    },
    /// A value is out of its meaningful range (a negative σ, a non-rotation matrix, a
    /// covariance of the wrong size, an angle that is not finite).
    #[error("{field}: {why}")]
    BadValue {
        /// Path of the field.
        field: String,
        /// What is wrong.
        why: String,
    },
    /// A bar names a target that is not in the file (one end missing).
    #[error("bars[{bar}]: end {name:?} is not a target of this file")]
    MissingBarEnd {
        /// Index of the bar.
        bar: usize,
        /// The name that was not found.
        name: String,
    },
    /// Two targets share a name, so bars and lengths could not say which is meant.
    #[error("targets[{index}]: name {name:?} is used twice")]
    DuplicateTarget {
        /// Index of the second use.
        index: usize,
        /// The name.
        name: String,
    },
}

fn header(
    what: &'static str,
    format: &str,
    version: u32,
    expected: &'static str,
) -> Result<(), FileError> {
    if format != expected {
        return Err(FileError::WrongFormat {
            what,
            found: format.to_owned(),
            expected,
        });
    }
    if version != VERSION {
        return Err(FileError::WrongVersion {
            what,
            found: version,
        });
    }
    Ok(())
}

fn parse<T: for<'de> Deserialize<'de>>(what: &'static str, text: &str) -> Result<T, FileError> {
    serde_json::from_str(text).map_err(|source| FileError::Syntax { what, source })
}

fn bad(field: impl Into<String>, why: impl Into<String>) -> FileError {
    FileError::BadValue {
        field: field.into(),
        why: why.into(),
    }
}

fn finite(field: &str, v: f64) -> Result<f64, FileError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(field, "not a finite number"))
    }
}

fn sigma(field: &str, v: f64) -> Result<f64, FileError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(bad(field, format!("{v} is not a non-negative σ")))
    }
}

// ---------------------------------------------------------------- CMM data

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

/// CMM data as points.
#[derive(Debug, Clone, PartialEq)]
pub struct CmmData {
    /// Station name.
    pub station: String,
    /// Vertical-table bead: points (mm) and table angles (rad).
    pub vertical_trace: (Vec<Vector3<f64>>, Vec<f64>),
    /// Horizontal-table bead: points (mm) and table angles (rad).
    pub horizontal_trace: (Vec<Vector3<f64>>, Vec<f64>),
    /// Laser spots (mm), from the laser outward.
    pub beam_spots: Vec<Vector3<f64>>,
}

/// Parses a `tscal-ntheo-cmm` file.
pub fn parse_cmm(text: &str) -> Result<CmmData, FileError> {
    let file: CmmFile = parse("CMM file", text)?;
    header("CMM file", &file.format, file.version, CMM_FORMAT)?;
    let trace =
        |name: &str, t: &[TracePoint]| -> Result<(Vec<Vector3<f64>>, Vec<f64>), FileError> {
            let mut points = Vec::with_capacity(t.len());
            let mut angles = Vec::with_capacity(t.len());
            for (k, p) in t.iter().enumerate() {
                let f = format!("{name}[{k}]");
                points.push(Vector3::new(
                    finite(&f, p.x_mm)?,
                    finite(&f, p.y_mm)?,
                    finite(&f, p.z_mm)?,
                ));
                angles.push(finite(&f, p.angle_deg)?.to_radians());
            }
            Ok((points, angles))
        };
    let beam_spots = file
        .beam_spots
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let f = format!("beam_spots[{k}]");
            Ok(Vector3::new(
                finite(&f, p.x_mm)?,
                finite(&f, p.y_mm)?,
                finite(&f, p.z_mm)?,
            ))
        })
        .collect::<Result<_, FileError>>()?;
    Ok(CmmData {
        vertical_trace: trace("vertical_trace", &file.vertical_trace)?,
        horizontal_trace: trace("horizontal_trace", &file.horizontal_trace)?,
        beam_spots,
        station: file.station,
    })
}

// ---------------------------------------------------------------- stations

/// A line in a file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineRecord {
    /// A point on the line, mm.
    pub point_mm: [f64; 3],
    /// Its direction: a unit vector (within 1e-3; renormalised on reading).
    pub direction: [f64; 3],
}

impl LineRecord {
    fn to_line(self, field: &str) -> Result<Line, FileError> {
        Line::from_rounded(Vector3::from(self.point_mm), Vector3::from(self.direction)).map_err(
            |source| FileError::BadLine {
                field: field.to_owned(),
                source,
            },
        )
    }

    fn from_line(line: &Line) -> Self {
        Self {
            point_mm: line.point_mm.into(),
            direction: line.direction.into_inner().into(),
        }
    }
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

impl ReadingConvention {
    /// The model angles of a pair of readings.
    pub fn angles(&self, reading: &AimReading) -> Angles {
        Angles {
            theta_rad: (self.horizontal_sign * (reading.horizontal_deg - self.horizontal_zero_deg))
                .to_radians(),
            phi_rad: (self.vertical_sign * (reading.vertical_deg - self.vertical_zero_deg))
                .to_radians(),
        }
    }

    /// The readings of a pair of model angles (the inverse of [`ReadingConvention::angles`]).
    pub fn reading(&self, angles: &Angles) -> AimReading {
        AimReading {
            horizontal_deg: angles.theta_rad.to_degrees() / self.horizontal_sign
                + self.horizontal_zero_deg,
            vertical_deg: angles.phi_rad.to_degrees() / self.vertical_sign + self.vertical_zero_deg,
        }
    }

    fn check(&self, field: &str) -> Result<(), FileError> {
        for (name, s) in [
            ("horizontal_sign", self.horizontal_sign),
            ("vertical_sign", self.vertical_sign),
        ] {
            if (s.abs() - 1.0).abs() > 0.0 {
                return Err(bad(
                    format!("{field}.{name}"),
                    format!("{s} is not +1 or -1"),
                ));
            }
        }
        finite(
            &format!("{field}.horizontal_zero_deg"),
            self.horizontal_zero_deg,
        )?;
        finite(
            &format!("{field}.vertical_zero_deg"),
            self.vertical_zero_deg,
        )?;
        Ok(())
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

/// A station read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct StationData {
    /// Name.
    pub name: String,
    /// Intrinsics.
    pub station: Station,
    /// Their covariance, if given.
    pub covariance: Option<IntrinsicsCovariance>,
    /// How readings map to model angles.
    pub readings: ReadingConvention,
}

fn matrix_rows(field: &str, rows: &[Vec<f64>], n: usize) -> Result<Vec<f64>, FileError> {
    if rows.len() != n || rows.iter().any(|r| r.len() != n) {
        return Err(bad(field, format!("must be {n} rows of {n} numbers")));
    }
    let mut out = Vec::with_capacity(n * n);
    for (i, row) in rows.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            out.push(finite(&format!("{field}[{i}][{j}]"), *v)?);
        }
    }
    Ok(out)
}

fn rows_of(values: &[f64], n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| values[i * n..(i + 1) * n].to_vec())
        .collect()
}

impl StationRecord {
    fn to_data(&self, prefix: &str) -> Result<StationData, FileError> {
        let station = Station {
            vertical: self.vertical.to_line(&format!("{prefix}vertical"))?,
            horizontal: self.horizontal.to_line(&format!("{prefix}horizontal"))?,
            sight: self.sight.to_line(&format!("{prefix}sight"))?,
        };
        let covariance = match &self.covariance {
            None => None,
            Some(rows) => {
                let values = matrix_rows(&format!("{prefix}covariance"), rows, INTRINSIC_COUNT)?;
                Some(IntrinsicsCovariance::from_row_slice(&values))
            }
        };
        let readings = self.readings.unwrap_or_default();
        readings.check(&format!("{prefix}readings"))?;
        Ok(StationData {
            name: self.name.clone(),
            station,
            covariance,
            readings,
        })
    }

    /// A record of a station.
    pub fn from_data(data: &StationData) -> Self {
        Self {
            name: data.name.clone(),
            vertical: LineRecord::from_line(&data.station.vertical),
            horizontal: LineRecord::from_line(&data.station.horizontal),
            sight: LineRecord::from_line(&data.station.sight),
            covariance: data.covariance.map(|c| {
                let row_major: Vec<f64> = c.transpose().iter().copied().collect();
                rows_of(&row_major, INTRINSIC_COUNT)
            }),
            readings: (data.readings != ReadingConvention::default()).then_some(data.readings),
        }
    }
}

/// Parses a `tscal-ntheo-station` file.
pub fn parse_station(text: &str) -> Result<StationData, FileError> {
    let file: StationFile = parse("station file", text)?;
    header("station file", &file.format, file.version, STATION_FORMAT)?;
    file.station.to_data("")
}

/// Writes a `tscal-ntheo-station` file.
pub fn write_station(data: &StationData) -> String {
    let file = StationFile {
        format: STATION_FORMAT.to_owned(),
        version: VERSION,
        station: StationRecord::from_data(data),
    };
    // Serialising plain structs of numbers and strings cannot fail.
    serde_json::to_string_pretty(&file).unwrap_or_default()
}

// ---------------------------------------------------------------- aims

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
}

/// An aims file read: the readings still as readings (their conversion to angles needs the
/// stations' [`ReadingConvention`]s).
#[derive(Debug, Clone, PartialEq)]
pub struct AimsData {
    /// Station names.
    pub stations: Vec<String>,
    /// 1σ of a reading, rad.
    pub angle_sigma_rad: f64,
    /// Targets with readings.
    pub targets: Vec<(String, Vec<Option<AimReading>>)>,
    /// Bars.
    pub bars: Vec<BarData>,
}

/// A bar (or a length to report) read from an aims file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarData {
    /// Indices of the end targets.
    pub ends: [usize; 2],
    /// Certified (or nominal) length, mm, if given.
    pub length_mm: Option<f64>,
    /// 1σ of the certified length, mm.
    pub sigma_mm: f64,
    /// A reference length from elsewhere, mm, if given.
    pub reference_mm: Option<f64>,
}

/// The default 1σ of a bar's certified length, mm.
pub const DEFAULT_BAR_SIGMA_MM: f64 = 0.001;

/// Parses a `tscal-ntheo-aims` file.
pub fn parse_aims(text: &str) -> Result<AimsData, FileError> {
    let file: AimsFile = parse("aims file", text)?;
    header("aims file", &file.format, file.version, AIMS_FORMAT)?;
    let angle_sigma_rad =
        sigma("angle_sigma_deg", file.angle_sigma_deg.unwrap_or(0.005))?.to_radians();
    let mut targets = Vec::with_capacity(file.targets.len());
    for (index, t) in file.targets.iter().enumerate() {
        if file.targets[..index].iter().any(|o| o.name == t.name) {
            return Err(FileError::DuplicateTarget {
                index,
                name: t.name.clone(),
            });
        }
        if t.aims.len() != file.stations.len() {
            return Err(bad(
                format!("targets[{index}].aims"),
                format!(
                    "{} entries for {} stations",
                    t.aims.len(),
                    file.stations.len()
                ),
            ));
        }
        for (s, a) in t.aims.iter().enumerate() {
            if let Some(a) = a {
                let f = format!("targets[{index}].aims[{s}]");
                finite(&f, a.horizontal_deg)?;
                finite(&f, a.vertical_deg)?;
            }
        }
        targets.push((t.name.clone(), t.aims.clone()));
    }
    let mut bars = Vec::with_capacity(file.bars.len());
    for (bar, b) in file.bars.iter().enumerate() {
        let mut ends = [0; 2];
        for (k, name) in b.ends.iter().enumerate() {
            ends[k] = file
                .targets
                .iter()
                .position(|t| &t.name == name)
                .ok_or_else(|| FileError::MissingBarEnd {
                    bar,
                    name: name.clone(),
                })?;
        }
        if ends[0] == ends[1] {
            return Err(bad(
                format!("bars[{bar}].ends"),
                "both ends are the same target",
            ));
        }
        let length = match b.length_mm {
            Some(l) if !(l.is_finite() && l > 0.0) => {
                return Err(bad(
                    format!("bars[{bar}].length_mm"),
                    format!("{l} is not a length"),
                ));
            }
            other => other,
        };
        let s = sigma(
            &format!("bars[{bar}].sigma_mm"),
            b.sigma_mm.unwrap_or(DEFAULT_BAR_SIGMA_MM),
        )?;
        let reference_mm = match b.reference_mm {
            Some(r) => Some(finite(&format!("bars[{bar}].reference_mm"), r)?),
            None => None,
        };
        bars.push(BarData {
            ends,
            length_mm: length,
            sigma_mm: s,
            reference_mm,
        });
    }
    Ok(AimsData {
        stations: file.stations,
        angle_sigma_rad,
        targets,
        bars,
    })
}

impl AimsData {
    /// The observations in model angles, with each station's reading convention (in the file's
    /// station order). Bars without a length are refused (`field` names them).
    pub fn to_aim_set(&self, conventions: &[ReadingConvention]) -> Result<AimSet, FileError> {
        let targets = self
            .targets
            .iter()
            .map(|(name, readings)| Target {
                name: name.clone(),
                aims: readings
                    .iter()
                    .zip(conventions)
                    .map(|(r, c)| r.map(|r| c.angles(&r)))
                    .collect(),
            })
            .collect();
        let bars = self
            .bars
            .iter()
            .enumerate()
            .map(|(k, bar)| {
                let length_mm = bar.length_mm.ok_or_else(|| {
                    bad(
                        format!("bars[{k}].length_mm"),
                        "a calibration bar needs its certified length",
                    )
                })?;
                Ok(Bar {
                    ends: bar.ends,
                    length_mm,
                    sigma_mm: bar.sigma_mm,
                })
            })
            .collect::<Result<_, FileError>>()?;
        Ok(AimSet {
            station_count: self.stations.len(),
            targets,
            bars,
        })
    }
}

/// Writes an aims file from model angles (with the identity reading convention).
pub fn write_aims(stations: &[String], angle_sigma_rad: f64, set: &AimSet) -> String {
    let identity = ReadingConvention::default();
    let file = AimsFile {
        format: AIMS_FORMAT.to_owned(),
        version: VERSION,
        stations: stations.to_vec(),
        angle_sigma_deg: Some(angle_sigma_rad.to_degrees()),
        targets: set
            .targets
            .iter()
            .map(|t| TargetRecord {
                name: t.name.clone(),
                aims: t
                    .aims
                    .iter()
                    .map(|a| a.map(|a| identity.reading(&a)))
                    .collect(),
            })
            .collect(),
        bars: set
            .bars
            .iter()
            .map(|b| BarRecord {
                ends: b.ends.map(|k| set.targets[k].name.clone()),
                length_mm: Some(b.length_mm),
                sigma_mm: Some(b.sigma_mm),
                reference_mm: None,
            })
            .collect(),
    };
    serde_json::to_string_pretty(&file).unwrap_or_default()
}

// ---------------------------------------------------------------- systems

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
}

/// A system read from a file, with each station's reading convention.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemData {
    /// The system.
    pub system: MeasuringSystem,
    /// Reading conventions in station order.
    pub readings: Vec<ReadingConvention>,
}

/// How far from orthonormal a rotation in a file may be (printed matrices are rounded; [W]'s
/// real R is printed to 5 significant digits, off by ~1e-5).
pub const ROTATION_TOLERANCE: f64 = 1e-3;

/// Parses a `tscal-ntheo-system` file.
pub fn parse_system(text: &str) -> Result<SystemData, FileError> {
    let file: SystemFile = parse("system file", text)?;
    header("system file", &file.format, file.version, SYSTEM_FORMAT)?;
    let angle_sigma_rad = sigma("angle_sigma_deg", file.angle_sigma_deg)?.to_radians();
    if file.stations.is_empty() {
        return Err(bad("stations", "a system needs at least one station"));
    }
    let mut stations = Vec::with_capacity(file.stations.len());
    let mut readings = Vec::with_capacity(file.stations.len());
    for (k, s) in file.stations.iter().enumerate() {
        let prefix = format!("stations[{k}].");
        let data = s.intrinsics.to_data(&format!("{prefix}intrinsics."))?;
        let field = format!("{prefix}rotation_first_from_station");
        let rows = s.rotation_first_from_station;
        let m = Matrix3::from_fn(|i, j| rows[i][j]);
        if !m.iter().all(|v| v.is_finite()) {
            return Err(bad(field, "not finite"));
        }
        let off = (m.transpose() * m - Matrix3::identity()).abs().max();
        if off > ROTATION_TOLERANCE || m.determinant() < 0.0 {
            return Err(bad(
                field,
                format!(
                    "not a proper rotation (|RᵀR − I| = {off:e}, det = {})",
                    m.determinant()
                ),
            ));
        }
        let pose_covariance = match &s.pose_covariance {
            None => None,
            Some(r) => Some(Matrix6::from_row_slice(&matrix_rows(
                &format!("{prefix}pose_covariance"),
                r,
                6,
            )?)),
        };
        let t = s.translation_mm;
        for v in t {
            finite(&format!("{prefix}translation_mm"), v)?;
        }
        stations.push(SystemStation {
            name: data.name,
            station: data.station,
            intrinsics_covariance: data.covariance,
            pose: Pose {
                first_from_station: Rotation3::from_matrix_eps(
                    &m,
                    1e-15,
                    100,
                    Rotation3::identity(),
                ),
                translation_mm: Vector3::from(t),
            },
            pose_covariance,
        });
        readings.push(data.readings);
    }
    Ok(SystemData {
        system: MeasuringSystem {
            stations,
            angle_sigma_rad,
        },
        readings,
    })
}

/// Writes a `tscal-ntheo-system` file.
pub fn write_system(data: &SystemData) -> String {
    let stations = data
        .system
        .stations
        .iter()
        .zip(&data.readings)
        .map(|(s, r)| {
            let m = s.pose.first_from_station.matrix();
            SystemStationRecord {
                intrinsics: StationRecord::from_data(&StationData {
                    name: s.name.clone(),
                    station: s.station,
                    covariance: s.intrinsics_covariance,
                    readings: *r,
                }),
                rotation_first_from_station: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)])),
                translation_mm: s.pose.translation_mm.into(),
                pose_covariance: s.pose_covariance.map(|c| {
                    let row_major: Vec<f64> = c.transpose().iter().copied().collect();
                    rows_of(&row_major, 6)
                }),
            }
        })
        .collect();
    let file = SystemFile {
        format: SYSTEM_FORMAT.to_owned(),
        version: VERSION,
        angle_sigma_deg: data.system.angle_sigma_rad.to_degrees(),
        stations,
    };
    serde_json::to_string_pretty(&file).unwrap_or_default()
}

// ---------------------------------------------------------------- simulation truth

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

impl TruthPose {
    /// A record of a pose.
    pub fn new(station: &str, pose: &Pose) -> Self {
        let m = pose.first_from_station.matrix();
        Self {
            station: station.to_owned(),
            rotation_first_from_station: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)])),
            translation_mm: pose.translation_mm.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const STATION: &str = r#"{
        "format": "tscal-ntheo-station", "version": 1, "name": "left",
        "vertical": {"point_mm": [301.9591, 291.4374, -535.8080], "direction": [0.0003, -0.0005, 1.0]},
        "horizontal": {"point_mm": [310.1742, 189.1041, -613.1614], "direction": [0.0225, 0.9997, -0.0009]},
        "sight": {"point_mm": [310.3943, 181.0313, -612.7528], "direction": [-0.9973, 0.0294, 0.0672]}
    }"#;

    #[test]
    fn a_station_file_round_trips() {
        let data = parse_station(STATION).unwrap();
        let again = parse_station(&write_station(&data)).unwrap();
        // Renormalising an already unit direction may change its last bit.
        for (a, b) in again
            .station
            .to_params()
            .iter()
            .zip(data.station.to_params())
        {
            assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0));
        }
    }

    #[test]
    fn zero_and_non_unit_directions_are_refused_with_the_field() {
        let zero = STATION.replace("[-0.9973, 0.0294, 0.0672]", "[0, 0, 0]");
        let err = parse_station(&zero).unwrap_err();
        assert!(
            matches!(&err, FileError::BadLine { field, source: LineError::ZeroDirection { .. } } if field == "sight"),
            "{err}"
        );
        let long = STATION.replace("[0.0003, -0.0005, 1.0]", "[0.0003, -0.0005, 1.1]");
        let err = parse_station(&long).unwrap_err();
        assert!(
            matches!(&err, FileError::BadLine { field, source: LineError::NotUnit { .. } } if field == "vertical"),
            "{err}"
        );
    }

    #[test]
    fn wrong_format_and_version_are_refused() {
        let other = STATION.replace("tscal-ntheo-station", "tscal-ntheo-aims");
        assert!(matches!(
            parse_station(&other),
            Err(FileError::WrongFormat { .. })
        ));
        let newer = STATION.replace("\"version\": 1", "\"version\": 2");
        assert!(matches!(
            parse_station(&newer),
            Err(FileError::WrongVersion { found: 2, .. })
        ));
    }

    const AIMS: &str = r#"{
        "format": "tscal-ntheo-aims", "version": 1, "stations": ["left", "right"],
        "targets": [
            {"name": "1", "aims": [{"horizontal_deg": 114.81, "vertical_deg": -1.32}, {"horizontal_deg": 55.725, "vertical_deg": -10.37}]},
            {"name": "2", "aims": [{"horizontal_deg": 130.975, "vertical_deg": -2.005}, null]}
        ],
        "bars": [{"ends": ["1", "2"], "length_mm": 900.081}]
    }"#;

    #[test]
    fn an_aims_file_parses_and_a_missing_bar_end_is_named() {
        let data = parse_aims(AIMS).unwrap();
        assert_eq!(
            data.bars,
            vec![BarData {
                ends: [0, 1],
                length_mm: Some(900.081),
                sigma_mm: DEFAULT_BAR_SIGMA_MM,
                reference_mm: None
            }]
        );
        assert!(data.targets[1].1[1].is_none());
        let missing = AIMS.replace("[\"1\", \"2\"]", "[\"1\", \"3\"]");
        assert!(
            matches!(parse_aims(&missing), Err(FileError::MissingBarEnd { bar: 0, name }) if name == "3")
        );
        let short = AIMS.replace(", null]", "]");
        assert!(matches!(
            parse_aims(&short),
            Err(FileError::BadValue { .. })
        ));
    }

    proptest! {
        #[test]
        fn parsers_never_panic_on_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let text = String::from_utf8_lossy(&bytes);
            let _ = parse_station(&text);
            let _ = parse_aims(&text);
            let _ = parse_system(&text);
            let _ = parse_cmm(&text);
        }

        #[test]
        fn parsers_never_panic_on_mutated_files(at in 0usize..600, byte in any::<u8>()) {
            for text in [STATION, AIMS] {
                let mut bytes = text.as_bytes().to_vec();
                let k = at % bytes.len();
                bytes[k] = byte;
                let text = String::from_utf8_lossy(&bytes);
                let _ = parse_station(&text);
                let _ = parse_aims(&text);
            }
        }
    }
}
