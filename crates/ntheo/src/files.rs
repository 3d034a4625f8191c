//! The N-theodolite files (the formats are `tscal_dataset::ntheo`, documented in `docs/ntheo.md`): CMM data, station
//! (intrinsics) files, aim/angle files, system (calibrated extrinsics) files and simulation truth.
//! Every file has a `format` name and a `version`; every field names its unit.
//!
//! Parsing is two steps: `tscal-dataset` reads the `*File` records (syntax, format and version,
//! with the file, line and column), then this module converts them to the model types
//! (meaning, with the field's path).

use std::path::Path;

use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3};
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
    /// A line in the file is unusable (zero or non-unit direction, non-finite number).
    #[error("{field}: {source}")]
    BadLine {
        /// Path of the field, e.g. `sight.direction`.
        field: String,
        /// What is wrong with the line (its direction's norm, a non-finite number).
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
        /// Index in `targets` of the second target with the name.
        index: usize,
        /// The name used twice.
        name: String,
    },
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
pub fn parse_cmm(text: &str, path: &Path) -> Result<CmmData, FileError> {
    let file: CmmFile = parse_file(text, path)?;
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

fn line_of(record: LineRecord, field: &str) -> Result<Line, FileError> {
    Line::from_rounded(
        Vector3::from(record.point_mm),
        Vector3::from(record.direction),
    )
    .map_err(|source| FileError::BadLine {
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

fn check_convention(c: &ReadingConvention, field: &str) -> Result<(), FileError> {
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

fn station_data(record: &StationRecord, prefix: &str) -> Result<StationData, FileError> {
    let station = Station {
        vertical: line_of(record.vertical, &format!("{prefix}vertical"))?,
        horizontal: line_of(record.horizontal, &format!("{prefix}horizontal"))?,
        sight: line_of(record.sight, &format!("{prefix}sight"))?,
    };
    let covariance = match &record.covariance {
        None => None,
        Some(rows) => {
            let values = matrix_rows(&format!("{prefix}covariance"), rows, INTRINSIC_COUNT)?;
            Some(IntrinsicsCovariance::from_row_slice(&values))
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
    station_data(&file.station, "")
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

// ---------------------------------------------------------------- aims

/// An aims file read: the readings still as readings (their conversion to angles needs the
/// stations' [`ReadingConvention`]s).
#[derive(Debug, Clone, PartialEq)]
pub struct AimsData {
    /// Station names.
    pub stations: Vec<String>,
    /// 1σ of a reading, rad.
    pub angle_sigma_rad: f64,
    /// Every target's name and, per station in `stations` order, its reading (`None`: that
    /// station did not aim at it).
    pub targets: Vec<(String, Vec<Option<AimReading>>)>,
    /// The scale bars (and lengths to report) between the targets.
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
pub fn parse_aims(text: &str, path: &Path) -> Result<AimsData, FileError> {
    let file: AimsFile = parse_file(text, path)?;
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
    let angle_sigma_rad = sigma("angle_sigma_deg", file.angle_sigma_deg)?.to_radians();
    if file.stations.is_empty() {
        return Err(bad("stations", "a system needs at least one station"));
    }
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
                // Checked just above: finite, orthonormal to ROTATION_TOLERANCE, det > 0.
                first_from_station: Rotation3::from_matrix_unchecked(
                    project_to_so3(&m).unwrap_or_else(Matrix3::identity),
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
                intrinsics: station_record(&StationData {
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
            matches!(&err, FileError::BadLine { field, source: LineError::ZeroDirection { .. } } if field == "sight"),
            "{err}"
        );
        let long = STATION.replace("[0.0003, -0.0005, 1.0]", "[0.0003, -0.0005, 1.1]");
        let err = parse_station(&long, Path::new("test.json")).unwrap_err();
        assert!(
            matches!(&err, FileError::BadLine { field, source: LineError::NotUnit { .. } } if field == "vertical"),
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
            matches!(parse_aims(&missing, Path::new("test.json")), Err(FileError::MissingBarEnd { bar: 0, name }) if name == "3")
        );
        let short = AIMS.replace(", null]", "]");
        assert!(matches!(
            parse_aims(&short, Path::new("test.json")),
            Err(FileError::BadValue { .. })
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
