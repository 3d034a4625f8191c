//! The N-theodolite files (the formats are `tscal_dataset::ntheo`, documented in `docs/ntheo.md`): CMM data, station
//! (intrinsics) files, aim/angle files, system (calibrated extrinsics) files and simulation truth.
//! Every file has a `format` name and a `version`; every field names its unit.
//!
//! Parsing is two steps: `tscal-dataset` reads the `*File` records (syntax, format and version,
//! with the file, line and column), then this module converts them to the model types
//! (meaning, with the field's path).

use std::path::{Path, PathBuf};

use faer::Mat;
use nalgebra::{Matrix3, Rotation3, Vector3};
use tscal_core::so3::project_to_so3;
use tscal_dataset::ntheo::{
    AIMS_FORMAT, AimReading, AimsFile, BarRecord, CmmFile, LineRecord, ReadingConvention,
    STATION_FORMAT, SYSTEM_FORMAT, StationFile, StationRecord, SystemFile, SystemStationRecord,
    TargetRecord, TracePoint, TruthPose, VERSION,
};
use tscal_dataset::parse_file;

use super::aims::{AimSet, Bar, Target};
use super::line::{Line, LineError};
use super::pose::Pose;
use super::station::{Angles, INTRINSIC_COUNT, Station};
use super::system::{IntrinsicsCovariance, MeasuringSystem, SystemStation};

/// A file cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FileError {
    /// The file cannot be read, is not JSON of the expected shape, or is of another format or
    /// version (the error names the file, the line and column or the field).
    #[error(transparent)]
    File(#[from] tscal_dataset::FileError),
    /// The file is well-formed but a value in it is unusable.
    #[error("{}: {source}", path.display())]
    Content {
        /// The file.
        path: PathBuf,
        /// Which field, and what is wrong with it.
        source: ContentError,
    },
}

/// What is wrong with a value of a well-formed file (the field's path is named).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ContentError {
    /// A line in the file is unusable (zero or non-unit direction, non-finite number).
    #[error("{field}: {source}")]
    BadLine {
        /// Path of the field, e.g. `sight.direction`.
        field: String,
        /// What is wrong with the line (its direction's norm, a non-finite number).
        source: LineError,
    },
    /// A value is out of its meaningful range (a negative σ, a non-rotation matrix, a
    /// covariance of the wrong size or not symmetric positive semi-definite, an angle that is
    /// not finite, parallel axes).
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
        /// Index in `targets` of the second target with the name.
        index: usize,
        /// The name used twice.
        name: String,
    },
}

impl ContentError {
    fn at(self, path: &Path) -> FileError {
        FileError::Content {
            path: path.to_owned(),
            source: self,
        }
    }
}

fn bad(field: impl Into<String>, why: impl Into<String>) -> ContentError {
    ContentError::BadValue {
        field: field.into(),
        why: why.into(),
    }
}

fn finite(field: &str, v: f64) -> Result<f64, ContentError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(field, "not a finite number"))
    }
}

fn sigma(field: &str, v: f64) -> Result<f64, ContentError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(bad(field, format!("{v} is not a non-negative σ")))
    }
}

// ---------------------------------------------------------------- CMM data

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

fn point_of(field: &str, x: f64, y: f64, z: f64) -> Result<Vector3<f64>, ContentError> {
    Ok(Vector3::new(
        finite(field, x)?,
        finite(field, y)?,
        finite(field, z)?,
    ))
}

type Trace = (Vec<Vector3<f64>>, Vec<f64>);

fn trace_of(name: &str, t: &[TracePoint]) -> Result<Trace, ContentError> {
    let mut points = Vec::with_capacity(t.len());
    let mut angles = Vec::with_capacity(t.len());
    for (k, p) in t.iter().enumerate() {
        let f = format!("{name}[{k}]");
        points.push(point_of(&f, p.x_mm, p.y_mm, p.z_mm)?);
        angles.push(finite(&format!("{f}.angle_deg"), p.angle_deg)?);
    }
    // Exactly equal readings (as written), not a tolerance: a table that turned reads otherwise.
    let spread = angles.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - angles.iter().copied().fold(f64::INFINITY, f64::min);
    if let [first, _, ..] = angles.as_slice()
        && spread <= 0.0
    {
        return Err(bad(
            name,
            format!(
                "every angle_deg is {first}: the table did not turn (or its readings were \
                 not recorded), so the trace gives neither the axis nor its rotation sense"
            ),
        ));
    }
    Ok((points, angles.iter().map(|a| a.to_radians()).collect()))
}

/// Parses a `tscal-ntheo-cmm` file.
pub fn parse_cmm(text: &str, path: &Path) -> Result<CmmData, FileError> {
    let file: CmmFile = parse_file(text, path)?;
    let beam_spots = file
        .beam_spots
        .iter()
        .enumerate()
        .map(|(k, p)| point_of(&format!("beam_spots[{k}]"), p.x_mm, p.y_mm, p.z_mm))
        .collect::<Result<_, ContentError>>()
        .map_err(|e| e.at(path))?;
    Ok(CmmData {
        vertical_trace: trace_of("vertical_trace", &file.vertical_trace).map_err(|e| e.at(path))?,
        horizontal_trace: trace_of("horizontal_trace", &file.horizontal_trace)
            .map_err(|e| e.at(path))?,
        beam_spots,
        station: file.station,
    })
}

// ---------------------------------------------------------------- stations

fn line_of(record: LineRecord, field: &str) -> Result<Line, ContentError> {
    Line::from_rounded(
        Vector3::from(record.point_mm),
        Vector3::from(record.direction),
    )
    .map_err(|source| ContentError::BadLine {
        field: field.to_owned(),
        source,
    })
}

fn line_record(line: &Line) -> LineRecord {
    LineRecord {
        point_mm: line.point_mm.into(),
        direction: line.direction.into_inner().into(),
    }
}

/// The model angles of a pair of readings under a station's reading convention: `θ =
/// horizontal_sign · (horizontal_deg − horizontal_zero_deg)`, likewise φ.
pub fn angles_of(convention: &ReadingConvention, reading: &AimReading) -> Angles {
    let c = convention;
    Angles {
        theta_rad: (c.horizontal_sign * (reading.horizontal_deg - c.horizontal_zero_deg))
            .to_radians(),
        phi_rad: (c.vertical_sign * (reading.vertical_deg - c.vertical_zero_deg)).to_radians(),
    }
}

/// The readings of a pair of model angles (the inverse of [`angles_of`]).
pub fn reading_of(convention: &ReadingConvention, angles: &Angles) -> AimReading {
    let c = convention;
    AimReading {
        horizontal_deg: angles.theta_rad.to_degrees() / c.horizontal_sign + c.horizontal_zero_deg,
        vertical_deg: angles.phi_rad.to_degrees() / c.vertical_sign + c.vertical_zero_deg,
    }
}

fn check_convention(c: &ReadingConvention, field: &str) -> Result<(), ContentError> {
    for (name, s) in [
        ("horizontal_sign", c.horizontal_sign),
        ("vertical_sign", c.vertical_sign),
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
        c.horizontal_zero_deg,
    )?;
    finite(&format!("{field}.vertical_zero_deg"), c.vertical_zero_deg)?;
    Ok(())
}

/// A station read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct StationData {
    /// The station's name, as the aims and system files refer to it.
    pub name: String,
    /// Its 18 intrinsic parameters: the three axis lines of [W] §II (vertical, horizontal, sight).
    pub station: Station,
    /// Their covariance, if given.
    pub covariance: Option<IntrinsicsCovariance>,
    /// How readings map to model angles.
    pub readings: ReadingConvention,
}

fn matrix_rows(field: &str, rows: &[Vec<f64>], n: usize) -> Result<Vec<f64>, ContentError> {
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

/// How far from symmetric a covariance may be, relative to its diagonal (files round numbers).
pub const COVARIANCE_SYMMETRY_TOLERANCE: f64 = 1e-9;

/// How negative a covariance's smallest eigenvalue may be, relative to its largest (rounding of
/// a positive semi-definite matrix written to 17 digits).
pub const COVARIANCE_DEFINITENESS_TOLERANCE: f64 = 1e-10;

/// A covariance from `n` rows of `n` (row-major values), checked to be symmetric and positive
/// semi-definite: a covariance that is neither is a mistake in the file, and propagated it
/// would give negative variances.
fn covariance_rows(field: &str, rows: &[Vec<f64>], n: usize) -> Result<Mat<f64>, ContentError> {
    let values = matrix_rows(field, rows, n)?;
    let m = Mat::from_fn(n, n, |i, j| values[i * n + j]);
    for i in 0..n {
        if m[(i, i)] < 0.0 {
            return Err(bad(
                format!("{field}[{i}][{i}]"),
                format!("a variance of {} is negative", m[(i, i)]),
            ));
        }
        for j in 0..i {
            let scale = (m[(i, i)] * m[(j, j)]).sqrt().max(f64::MIN_POSITIVE);
            if (m[(i, j)] - m[(j, i)]).abs() > COVARIANCE_SYMMETRY_TOLERANCE * scale {
                return Err(bad(
                    format!("{field}[{i}][{j}]"),
                    format!(
                        "{} differs from [{j}][{i}] = {}: a covariance is symmetric",
                        m[(i, j)],
                        m[(j, i)]
                    ),
                ));
            }
        }
    }
    let eigenvalues = m
        .self_adjoint_eigenvalues(faer::Side::Lower)
        .map_err(|_| bad(field, "its eigenvalues cannot be computed"))?;
    let largest = eigenvalues.iter().copied().fold(0.0, f64::max);
    let smallest = eigenvalues.iter().copied().fold(f64::INFINITY, f64::min);
    if smallest < -COVARIANCE_DEFINITENESS_TOLERANCE * largest.max(f64::MIN_POSITIVE) {
        return Err(bad(
            field,
            format!(
                "not positive semi-definite (eigenvalue {smallest:e}, largest {largest:e}): \
                 some combination of the parameters would have a negative variance"
            ),
        ));
    }
    Ok(m)
}

fn rows_of(values: &[f64], n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| values[i * n..(i + 1) * n].to_vec())
        .collect()
}

/// Smallest angle between two axes of a station that must not be parallel (the horizontal axis
/// and the vertical one, the sight axis and the horizontal one), rad: below it a table's
/// rotation would not move the beam independently of the other's.
pub const MIN_AXIS_ANGLE_RAD: f64 = 1e-3;

fn station_data(record: &StationRecord, prefix: &str) -> Result<StationData, ContentError> {
    let station = Station {
        vertical: line_of(record.vertical, &format!("{prefix}vertical"))?,
        horizontal: line_of(record.horizontal, &format!("{prefix}horizontal"))?,
        sight: line_of(record.sight, &format!("{prefix}sight"))?,
    };
    for (a, b, line, why) in [
        (
            "vertical",
            "horizontal",
            (&station.vertical, &station.horizontal),
            "θ and φ would turn the beam about one line",
        ),
        (
            "horizontal",
            "sight",
            (&station.horizontal, &station.sight),
            "φ would only spin the beam about itself",
        ),
    ] {
        let angle = line.0.direction.cross(&line.1.direction).norm().asin();
        if angle < MIN_AXIS_ANGLE_RAD {
            return Err(bad(
                format!("{prefix}{b}.direction"),
                format!(
                    "station {:?}: the {b} axis is parallel to the {a} axis ({angle:.1e} rad \
                     apart, at least {MIN_AXIS_ANGLE_RAD:.0e} needed): {why}",
                    record.name
                ),
            ));
        }
    }
    let covariance = match &record.covariance {
        None => None,
        Some(rows) => {
            let m = covariance_rows(&format!("{prefix}covariance"), rows, INTRINSIC_COUNT)?;
            Some(IntrinsicsCovariance::from_fn(|i, j| m[(i, j)]))
        }
    };
    let readings = record.readings.unwrap_or_default();
    check_convention(&readings, &format!("{prefix}readings"))?;
    Ok(StationData {
        name: record.name.clone(),
        station,
        covariance,
        readings,
    })
}

/// The record of a station.
pub fn station_record(data: &StationData) -> StationRecord {
    StationRecord {
        name: data.name.clone(),
        vertical: line_record(&data.station.vertical),
        horizontal: line_record(&data.station.horizontal),
        sight: line_record(&data.station.sight),
        covariance: data.covariance.map(|c| {
            let row_major: Vec<f64> = c.transpose().iter().copied().collect();
            rows_of(&row_major, INTRINSIC_COUNT)
        }),
        readings: (data.readings != ReadingConvention::default()).then_some(data.readings),
    }
}

/// Parses a `tscal-ntheo-station` file.
pub fn parse_station(text: &str, path: &Path) -> Result<StationData, FileError> {
    let file: StationFile = parse_file(text, path)?;
    station_data(&file.station, "").map_err(|e| e.at(path))
}

/// Writes a `tscal-ntheo-station` file.
pub fn write_station(data: &StationData) -> String {
    let file = StationFile {
        format: STATION_FORMAT.to_owned(),
        version: VERSION,
        station: station_record(data),
    };
    // Serialising plain structs of numbers and strings cannot fail.
    serde_json::to_string_pretty(&file).unwrap_or_default()
}

/// Station files that do not belong to an aims (or angles) file as given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StationMatchError {
    /// A different number of station files than the aims name.
    #[error("the aims name {} stations ({}) but {given} station files were given", expected.len(), expected.join(", "))]
    Count {
        /// The aims file's stations.
        expected: Vec<String>,
        /// Station files given.
        given: usize,
    },
    /// The same station (file) was given twice.
    #[error(
        "station {name:?} is given twice (as station files {first} and {second}, counting from 1)"
    )]
    Twice {
        /// Its name.
        name: String,
        /// Its first position, from 1.
        first: usize,
        /// Its second position, from 1.
        second: usize,
    },
    /// The stations are the right ones in another order (swapped files).
    #[error("the station files are in the order [{}] but the aims list [{}]: give them in the aims' order", given.join(", "), expected.join(", "))]
    Order {
        /// The aims file's stations.
        expected: Vec<String>,
        /// The station files' names, in the order given.
        given: Vec<String>,
    },
    /// A station file is for a station the aims do not name.
    #[error("station file {position} is for {name:?}, which the aims do not name (they list [{}])", expected.join(", "))]
    Unknown {
        /// Its position, from 1.
        position: usize,
        /// Its name.
        name: String,
        /// The aims file's stations.
        expected: Vec<String>,
    },
}

/// Checks that the stations `given` (by name, in the order given) are exactly those `expected`
/// (an aims file's `stations`), in that order: swapped files, a file given twice, or a station
/// the aims do not know are refused.
pub fn match_stations(expected: &[String], given: &[&str]) -> Result<(), StationMatchError> {
    for (k, name) in given.iter().enumerate() {
        if let Some(first) = given[..k].iter().position(|n| n == name) {
            return Err(StationMatchError::Twice {
                name: (*name).to_owned(),
                first: first + 1,
                second: k + 1,
            });
        }
    }
    if given.len() != expected.len() {
        return Err(StationMatchError::Count {
            expected: expected.to_vec(),
            given: given.len(),
        });
    }
    if let Some((k, name)) = given
        .iter()
        .enumerate()
        .find(|(_, n)| !expected.iter().any(|e| e == *n))
    {
        return Err(StationMatchError::Unknown {
            position: k + 1,
            name: (*name).to_owned(),
            expected: expected.to_vec(),
        });
    }
    if given.iter().zip(expected).any(|(g, e)| g != e) {
        return Err(StationMatchError::Order {
            expected: expected.to_vec(),
            given: given.iter().map(|n| (*n).to_owned()).collect(),
        });
    }
    Ok(())
}

// ---------------------------------------------------------------- aims

/// An aims file read: the readings still as readings (their conversion to angles needs the
/// stations' [`ReadingConvention`]s).
#[derive(Debug, Clone, PartialEq)]
pub struct AimsData {
    /// The file it was read from (named in the errors of [`AimsData::to_aim_set`]).
    pub path: PathBuf,
    /// Station names.
    pub stations: Vec<String>,
    /// 1σ of a reading, rad.
    pub angle_sigma_rad: f64,
    /// Every target's name and, per station in `stations` order, its reading (`None`: that
    /// station did not aim at it).
    pub targets: Vec<(String, Vec<Option<AimReading>>)>,
    /// The scale bars (and lengths to report) between the targets.
    pub bars: Vec<BarData>,
    /// Readings that differ from their source, with the printed value and why.
    pub corrections: Vec<Correction>,
}

/// A bar (or a length to report) read from an aims file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarData {
    /// Indices of the end targets.
    pub ends: [usize; 2],
    /// Certified (or nominal) length, mm, if given.
    pub length_mm: Option<f64>,
    /// 1σ of the certified length, mm (positive).
    pub sigma_mm: f64,
    /// A reference length from elsewhere, mm, if given.
    pub reference_mm: Option<f64>,
}

/// A reading of an aims file that was changed from its source.
#[derive(Debug, Clone, PartialEq)]
pub struct Correction {
    /// Index of the target.
    pub target: usize,
    /// Index of the station.
    pub station: usize,
    /// The vertical reading (else the horizontal one).
    pub vertical: bool,
    /// The value as printed, degrees.
    pub printed_deg: f64,
    /// The value the file uses, degrees.
    pub used_deg: f64,
    /// Why.
    pub why: String,
}

/// The default 1σ of a bar's certified length, mm.
pub const DEFAULT_BAR_SIGMA_MM: f64 = 0.001;

/// Parses a `tscal-ntheo-aims` file.
pub fn parse_aims(text: &str, path: &Path) -> Result<AimsData, FileError> {
    let file: AimsFile = parse_file(text, path)?;
    aims_data(file, path).map_err(|e| e.at(path))
}

fn aims_data(file: AimsFile, path: &Path) -> Result<AimsData, ContentError> {
    let angle_sigma_rad =
        sigma("angle_sigma_deg", file.angle_sigma_deg.unwrap_or(0.005))?.to_radians();
    let mut targets = Vec::with_capacity(file.targets.len());
    let mut index_of = std::collections::HashMap::with_capacity(file.targets.len());
    for (index, t) in file.targets.iter().enumerate() {
        if index_of.insert(t.name.as_str(), index).is_some() {
            return Err(ContentError::DuplicateTarget {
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
            ends[k] = *index_of
                .get(name.as_str())
                .ok_or_else(|| ContentError::MissingBarEnd {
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
        let s = b.sigma_mm.unwrap_or(DEFAULT_BAR_SIGMA_MM);
        if !(s.is_finite() && s > 0.0) {
            return Err(bad(
                format!("bars[{bar}].sigma_mm"),
                format!(
                    "{s} is not a positive σ: a certified length is never exact, and a zero σ \
                     would make the bar a hard constraint of infinite weight"
                ),
            ));
        }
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
    let mut corrections = Vec::with_capacity(file.corrections.len());
    for (k, c) in file.corrections.iter().enumerate() {
        let field = |name: &str| format!("corrections[{k}].{name}");
        let target = *index_of
            .get(c.target.as_str())
            .ok_or_else(|| bad(field("target"), format!("{:?} is not a target", c.target)))?;
        let station = file
            .stations
            .iter()
            .position(|s| s == &c.station)
            .ok_or_else(|| {
                bad(
                    field("station"),
                    format!("{:?} is not a station", c.station),
                )
            })?;
        let vertical = match c.field.as_str() {
            "horizontal_deg" => false,
            "vertical_deg" => true,
            other => {
                return Err(bad(
                    field("field"),
                    format!("{other:?} is neither \"horizontal_deg\" nor \"vertical_deg\""),
                ));
            }
        };
        let reading = targets[target].1[station]
            .ok_or_else(|| bad(field("station"), "that station did not aim at the target"))?;
        corrections.push(Correction {
            target,
            station,
            vertical,
            printed_deg: finite(&field("printed"), c.printed)?,
            used_deg: if vertical {
                reading.vertical_deg
            } else {
                reading.horizontal_deg
            },
            why: c.why.clone(),
        });
    }
    Ok(AimsData {
        path: path.to_owned(),
        stations: file.stations,
        angle_sigma_rad,
        targets,
        bars,
        corrections,
    })
}

impl AimsData {
    /// The observations in model angles, with each station's reading convention (in the file's
    /// station order). Bars without a length are refused (the error names the file and bar).
    pub fn to_aim_set(&self, conventions: &[ReadingConvention]) -> Result<AimSet, FileError> {
        let targets = self
            .targets
            .iter()
            .map(|(name, readings)| Target {
                name: name.clone(),
                aims: readings
                    .iter()
                    .zip(conventions)
                    .map(|(r, c)| r.map(|r| angles_of(c, &r)))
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
                    .at(&self.path)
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

    /// The observations of the targets only (for a measurement: the bars are lengths to report,
    /// which need no certified length).
    pub fn to_targets(&self, conventions: &[ReadingConvention]) -> Vec<Vec<Option<Angles>>> {
        self.targets
            .iter()
            .map(|(_, readings)| {
                readings
                    .iter()
                    .zip(conventions)
                    .map(|(r, c)| r.map(|r| angles_of(c, &r)))
                    .collect()
            })
            .collect()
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
                    .map(|a| a.map(|a| reading_of(&identity, &a)))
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
        corrections: Vec::new(),
    };
    serde_json::to_string_pretty(&file).unwrap_or_default()
}

// ---------------------------------------------------------------- systems

/// A system read from a file, with each station's reading convention.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemData {
    /// The stations' intrinsics and poses, ready to measure points.
    pub system: MeasuringSystem,
    /// Reading conventions in station order.
    pub readings: Vec<ReadingConvention>,
}

/// How far from orthonormal a rotation in a file may be (printed matrices are rounded; [W]'s
/// real R is printed to 5 significant digits, off by ~1e-5).
pub const ROTATION_TOLERANCE: f64 = 1e-3;

/// Parses a `tscal-ntheo-system` file.
pub fn parse_system(text: &str, path: &Path) -> Result<SystemData, FileError> {
    let file: SystemFile = parse_file(text, path)?;
    system_data(&file).map_err(|e| e.at(path))
}

fn system_data(file: &SystemFile) -> Result<SystemData, ContentError> {
    let angle_sigma_rad = sigma("angle_sigma_deg", file.angle_sigma_deg)?.to_radians();
    if file.stations.is_empty() {
        return Err(bad("stations", "a system needs at least one station"));
    }
    let n = 6 * (file.stations.len() - 1);
    let mut joint = match &file.joint_pose_covariance {
        Some(rows) => Some(covariance_rows("joint_pose_covariance", rows, n)?),
        None => None,
    };
    let from_blocks = joint.is_none();
    let mut stations = Vec::with_capacity(file.stations.len());
    let mut readings = Vec::with_capacity(file.stations.len());
    for (k, s) in file.stations.iter().enumerate() {
        let prefix = format!("stations[{k}].");
        let data = station_data(&s.intrinsics, &format!("{prefix}intrinsics."))?;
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
        if let Some(r) = &s.pose_covariance {
            let field = format!("{prefix}pose_covariance");
            if k == 0 {
                return Err(bad(
                    field,
                    "the first station's pose is the frame; it has no covariance",
                ));
            }
            let block = covariance_rows(&field, r, 6)?;
            let at = 6 * (k - 1);
            if from_blocks {
                let j = joint.get_or_insert_with(|| Mat::zeros(n, n));
                for i in 0..6 {
                    for c in 0..6 {
                        j[(at + i, at + c)] = block[(i, c)];
                    }
                }
            } else if let Some(j) = &joint {
                let differs = (0..36).any(|e| {
                    let (i, c) = (e / 6, e % 6);
                    let scale = (block[(i, i)] * block[(c, c)])
                        .sqrt()
                        .max(f64::MIN_POSITIVE);
                    (j[(at + i, at + c)] - block[(i, c)]).abs() > 1e-9 * scale
                });
                if differs {
                    return Err(bad(
                        field,
                        "differs from its diagonal block of joint_pose_covariance",
                    ));
                }
            }
        }
        let t = s.translation_mm;
        for v in t {
            finite(&format!("{prefix}translation_mm"), v)?;
        }
        stations.push(SystemStation {
            name: data.name,
            station: data.station,
            intrinsics_covariance: data.covariance,
            pose: Pose {
                // Checked just above: finite, orthonormal to ROTATION_TOLERANCE, det > 0.
                first_from_station: Rotation3::from_matrix_unchecked(
                    project_to_so3(&m).unwrap_or_else(Matrix3::identity),
                ),
                translation_mm: Vector3::from(t),
            },
        });
        readings.push(data.readings);
    }
    Ok(SystemData {
        system: MeasuringSystem {
            stations,
            pose_covariance: joint,
            angle_sigma_rad,
        },
        readings,
    })
}

/// Writes a `tscal-ntheo-system` file: each station's own pose covariance block and, with three
/// or more stations, the joint covariance whose off-diagonal blocks correlate their poses.
pub fn write_system(data: &SystemData) -> String {
    let system = &data.system;
    let stations = system
        .stations
        .iter()
        .zip(&data.readings)
        .enumerate()
        .map(|(k, (s, r))| {
            let m = s.pose.first_from_station.matrix();
            SystemStationRecord {
                intrinsics: station_record(&StationData {
                    name: s.name.clone(),
                    station: s.station,
                    covariance: s.intrinsics_covariance,
                    readings: *r,
                }),
                rotation_first_from_station: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)])),
                translation_mm: s.pose.translation_mm.into(),
                pose_covariance: system.pose_covariance_block(k, k).map(|c| {
                    let row_major: Vec<f64> = c.transpose().iter().copied().collect();
                    rows_of(&row_major, 6)
                }),
            }
        })
        .collect();
    let joint_pose_covariance = system
        .pose_covariance
        .as_ref()
        .filter(|_| system.stations.len() >= 3)
        .map(|c| {
            (0..c.nrows())
                .map(|i| (0..c.ncols()).map(|j| c[(i, j)]).collect())
                .collect()
        });
    let file = SystemFile {
        format: SYSTEM_FORMAT.to_owned(),
        version: VERSION,
        angle_sigma_deg: system.angle_sigma_rad.to_degrees(),
        stations,
        joint_pose_covariance,
    };
    serde_json::to_string_pretty(&file).unwrap_or_default()
}

// ---------------------------------------------------------------- simulation truth

/// The record of a true pose.
pub fn truth_pose(station: &str, pose: &Pose) -> TruthPose {
    let m = pose.first_from_station.matrix();
    TruthPose {
        station: station.to_owned(),
        rotation_first_from_station: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)])),
        translation_mm: pose.translation_mm.into(),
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
        let data = parse_station(STATION, Path::new("test.json")).unwrap();
        let again = parse_station(&write_station(&data), Path::new("test.json")).unwrap();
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
        let err = parse_station(&zero, Path::new("test.json")).unwrap_err();
        assert!(
            matches!(&err, FileError::Content { source: ContentError::BadLine { field, source: LineError::ZeroDirection { .. } }, .. } if field == "sight"),
            "{err}"
        );
        let long = STATION.replace("[0.0003, -0.0005, 1.0]", "[0.0003, -0.0005, 1.1]");
        let err = parse_station(&long, Path::new("test.json")).unwrap_err();
        assert!(
            matches!(&err, FileError::Content { source: ContentError::BadLine { field, source: LineError::NotUnit { .. } }, .. } if field == "vertical"),
            "{err}"
        );
    }

    #[test]
    fn wrong_format_and_version_are_refused() {
        let other = STATION.replace("tscal-ntheo-station", "tscal-ntheo-aims");
        assert!(matches!(
            parse_station(&other, Path::new("test.json")),
            Err(FileError::File(
                tscal_dataset::FileError::WrongFormat { .. }
            ))
        ));
        let newer = STATION.replace("\"version\": 1", "\"version\": 2");
        assert!(matches!(
            parse_station(&newer, Path::new("test.json")),
            Err(FileError::File(
                tscal_dataset::FileError::UnsupportedVersion { found: 2, .. }
            ))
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
        let data = parse_aims(AIMS, Path::new("test.json")).unwrap();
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
            matches!(parse_aims(&missing, Path::new("test.json")), Err(FileError::Content { source: ContentError::MissingBarEnd { bar: 0, name }, .. }) if name == "3")
        );
        let short = AIMS.replace(", null]", "]");
        assert!(matches!(
            parse_aims(&short, Path::new("test.json")),
            Err(FileError::Content {
                source: ContentError::BadValue { .. },
                ..
            })
        ));
    }

    fn content_error(result: Result<impl std::fmt::Debug, FileError>) -> ContentError {
        match result {
            Err(FileError::Content { source, path }) => {
                assert_eq!(path, Path::new("test.json"));
                source
            }
            other => panic!("expected a content error, got {other:?}"),
        }
    }

    fn why(e: &ContentError) -> String {
        match e {
            ContentError::BadValue { field, why } => format!("{field}: {why}"),
            other => panic!("expected a bad value, got {other:?}"),
        }
    }

    #[test]
    fn parallel_axes_are_refused_naming_the_station() {
        let parallel = STATION.replace("[0.0225, 0.9997, -0.0009]", "[0.0003, -0.0005, 1.0]");
        let e = content_error(parse_station(&parallel, Path::new("test.json")));
        let w = why(&e);
        assert!(w.starts_with("horizontal.direction: station \"left\": the horizontal axis is parallel to the vertical axis"), "{w}");
        let beam = STATION.replace("[-0.9973, 0.0294, 0.0672]", "[0.0225, 0.9997, -0.0009]");
        let w = why(&content_error(parse_station(&beam, Path::new("test.json"))));
        assert!(
            w.contains("the sight axis is parallel to the horizontal axis"),
            "{w}"
        );
    }

    fn with_covariance(rows: &[Vec<f64>]) -> String {
        STATION.replace(
            "\"name\": \"left\",",
            &format!(
                "\"name\": \"left\", \"covariance\": {},",
                serde_json::to_string(rows).unwrap()
            ),
        )
    }

    #[test]
    fn non_symmetric_and_indefinite_covariances_are_refused() {
        let identity: Vec<Vec<f64>> = (0..18)
            .map(|i| (0..18).map(|j| if i == j { 1e-6 } else { 0.0 }).collect())
            .collect();
        assert!(parse_station(&with_covariance(&identity), Path::new("test.json")).is_ok());
        let mut skew = identity.clone();
        skew[3][1] = 5e-7;
        let w = why(&content_error(parse_station(
            &with_covariance(&skew),
            Path::new("test.json"),
        )));
        assert!(
            w.starts_with("covariance[3][1]: 0.0000005 differs from [1][3]"),
            "{w}"
        );
        let mut indefinite = identity.clone();
        indefinite[0][1] = 2e-6;
        indefinite[1][0] = 2e-6;
        let w = why(&content_error(parse_station(
            &with_covariance(&indefinite),
            Path::new("test.json"),
        )));
        assert!(w.contains("not positive semi-definite"), "{w}");
        let mut negative = identity;
        negative[4][4] = -1e-6;
        let w = why(&content_error(parse_station(
            &with_covariance(&negative),
            Path::new("test.json"),
        )));
        assert!(w.contains("is negative"), "{w}");
    }

    #[test]
    fn a_bar_sigma_of_zero_is_refused() {
        let zero = AIMS.replace(
            "\"length_mm\": 900.081}",
            "\"length_mm\": 900.081, \"sigma_mm\": 0}",
        );
        let w = why(&content_error(parse_aims(&zero, Path::new("test.json"))));
        assert!(
            w.starts_with("bars[0].sigma_mm: 0 is not a positive σ"),
            "{w}"
        );
    }

    #[test]
    fn a_cmm_trace_with_all_angles_equal_is_refused() {
        let point = |a: f64, x: f64| {
            format!("{{\"angle_deg\": {a}, \"x_mm\": {x}, \"y_mm\": 0, \"z_mm\": 0}}")
        };
        let trace = |angles: [f64; 4]| {
            let p: Vec<String> = angles
                .iter()
                .enumerate()
                .map(|(k, a)| point(*a, k as f64))
                .collect();
            format!("[{}]", p.join(", "))
        };
        let cmm = |vertical: [f64; 4]| {
            format!(
                "{{\"format\": \"tscal-ntheo-cmm\", \"version\": 1, \"station\": \"left\", \"vertical_trace\": {}, \"horizontal_trace\": {}, \"beam_spots\": []}}",
                trace(vertical),
                trace([0.0, 5.0, 10.0, 15.0])
            )
        };
        assert!(parse_cmm(&cmm([0.0, 10.0, 20.0, 30.0]), Path::new("test.json")).is_ok());
        let w = why(&content_error(parse_cmm(
            &cmm([7.0; 4]),
            Path::new("test.json"),
        )));
        assert!(
            w.starts_with("vertical_trace: every angle_deg is 7: the table did not turn"),
            "{w}"
        );
    }

    #[test]
    fn station_files_must_match_the_aims_by_name_and_order() {
        let aims = ["left".to_owned(), "right".to_owned()];
        assert_eq!(match_stations(&aims, &["left", "right"]), Ok(()));
        assert!(matches!(
            match_stations(&aims, &["right", "left"]),
            Err(StationMatchError::Order { .. })
        ));
        assert_eq!(
            match_stations(&aims, &["left", "left"]),
            Err(StationMatchError::Twice {
                name: "left".into(),
                first: 1,
                second: 2
            })
        );
        assert!(matches!(
            match_stations(&aims, &["left", "third"]),
            Err(StationMatchError::Unknown { position: 2, .. })
        ));
        assert!(matches!(
            match_stations(&aims, &["left"]),
            Err(StationMatchError::Count { given: 1, .. })
        ));
    }

    proptest! {
        #[test]
        fn parsers_never_panic_on_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let text = String::from_utf8_lossy(&bytes);
            let _ = parse_station(&text, Path::new("test.json"));
            let _ = parse_aims(&text, Path::new("test.json"));
            let _ = parse_system(&text, Path::new("test.json"));
            let _ = parse_cmm(&text, Path::new("test.json"));
        }

        #[test]
        fn parsers_never_panic_on_mutated_files(at in 0usize..600, byte in any::<u8>()) {
            for text in [STATION, AIMS] {
                let mut bytes = text.as_bytes().to_vec();
                let k = at % bytes.len();
                bytes[k] = byte;
                let text = String::from_utf8_lossy(&bytes);
                let _ = parse_station(&text, Path::new("test.json"));
                let _ = parse_aims(&text, Path::new("test.json"));
            }
        }
    }
}
