//! Reading and writing dataset and truth files.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::error::{FieldProblem, FileError, Location, Section};
use crate::sensor::{SENSOR_DATASET_FORMAT, SENSOR_DATASET_VERSION, SensorDataset};
use crate::truth::{SENSOR_TRUTH_FORMAT, SENSOR_TRUTH_VERSION, SensorTruth};
use crate::validate;

/// A JSON file with a `format` name and a `version`: every file format of tscal reads through
/// [`parse_file`] and [`load_file`], so every one reports a problem the same way — the file,
/// the line and column where JSON syntax fails, the field (and, for datasets, the position) where
/// a value is missing, mistyped or impossible.
pub trait VersionedFile: DeserializeOwned {
    /// The `format` the file must have.
    const FORMAT: &'static str;
    /// The `version` this build writes (and the newest it reads).
    const VERSION: u32;
    /// The oldest `version` this build still reads (by default only [`Self::VERSION`]).
    const OLDEST_VERSION: u32 = Self::VERSION;

    /// Where a field is, from serde's path of keys and indices: a dataset names the run and the
    /// position; by default the path is a field of the top level (`runs.imaging[3].alpha_deg`).
    fn locate(value: &Value, segments: &[String]) -> (Location, String) {
        let _ = value;
        (Location::section(Section::Top), field_path(segments))
    }

    /// The checks of the values that the file's type makes beyond its syntax; `path` names the
    /// file in errors.
    fn check(&self, path: &Path) -> Result<(), FileError> {
        let _ = path;
        Ok(())
    }

    /// [`parse_file`] of this type.
    fn parse(text: &str, path: &Path) -> Result<Self, FileError> {
        parse_file(text, path)
    }

    /// [`load_file`] of this type.
    fn load(path: &Path) -> Result<Self, FileError> {
        load_file(path)
    }
}

/// Parses and checks a versioned file from text; `path` only names it in errors. The `format`
/// and `version` are checked first, so that a file of another kind or version gets that error
/// rather than a confusing one about its fields.
pub fn parse_file<T: VersionedFile>(text: &str, path: &Path) -> Result<T, FileError> {
    let value = parse_json(text, path)?;
    check_header(&value, path, T::FORMAT, T::OLDEST_VERSION..=T::VERSION)?;
    let file: T = deserialize(&value, path, T::locate)?;
    file.check(path)?;
    Ok(file)
}

/// Reads, parses and checks a versioned file.
pub fn load_file<T: VersionedFile>(path: &Path) -> Result<T, FileError> {
    parse_file(&read(path)?, path)
}

/// Writes a record as pretty JSON ([`to_pretty_json`]).
pub fn save_file<T: Serialize>(path: &Path, record: &T) -> Result<(), FileError> {
    write(path, &to_pretty_json(record))
}

/// A field's path written as in the file's documentation: keys joined by `.`, indices in
/// brackets (`runs.imaging[3].alpha_deg`); `(record)` for the whole record.
pub fn field_path(segments: &[String]) -> String {
    let mut out = String::new();
    for segment in segments {
        if segment.parse::<usize>().is_ok() {
            out.push('[');
            out.push_str(segment);
            out.push(']');
        } else {
            if !out.is_empty() {
                out.push('.');
            }
            out.push_str(segment);
        }
    }
    if out.is_empty() {
        "(record)".to_owned()
    } else {
        out
    }
}

impl VersionedFile for SensorDataset {
    const FORMAT: &'static str = SENSOR_DATASET_FORMAT;
    const VERSION: u32 = SENSOR_DATASET_VERSION;

    fn locate(value: &Value, segments: &[String]) -> (Location, String) {
        locate_in_dataset(value, segments)
    }

    fn check(&self, path: &Path) -> Result<(), FileError> {
        validate::sensor_dataset(self, path)
    }
}

impl VersionedFile for SensorTruth {
    const FORMAT: &'static str = SENSOR_TRUTH_FORMAT;
    const VERSION: u32 = SENSOR_TRUTH_VERSION;
}

/// Reads and validates a sensor dataset file. Image references are checked to exist relative
/// to the file's directory.
pub fn load_sensor_dataset(path: &Path) -> Result<SensorDataset, FileError> {
    let dataset: SensorDataset = load_file(path)?;
    validate::image_files(&dataset, path)?;
    Ok(dataset)
}

/// Parses and validates a sensor dataset from text; `path` only names it in errors. Image
/// files are not looked at.
pub fn parse_sensor_dataset(text: &str, path: &Path) -> Result<SensorDataset, FileError> {
    parse_file(text, path)
}

/// Validates a dataset and writes it as pretty JSON (byte-identical for identical data).
pub fn write_sensor_dataset(path: &Path, dataset: &SensorDataset) -> Result<(), FileError> {
    validate::sensor_dataset(dataset, path)?;
    save_file(path, dataset)
}

/// Reads a truth file.
pub fn load_sensor_truth(path: &Path) -> Result<SensorTruth, FileError> {
    load_file(path)
}

/// Parses a truth file from text; `path` only names it in errors.
pub fn parse_sensor_truth(text: &str, path: &Path) -> Result<SensorTruth, FileError> {
    parse_file(text, path)
}

/// Writes a truth file as pretty JSON.
pub fn write_sensor_truth(path: &Path, truth: &SensorTruth) -> Result<(), FileError> {
    save_file(path, truth)
}

/// Pretty JSON with a final newline. Floats are written in the shortest form that reads back
/// to the same `f64` (and are read back exactly: `serde_json`'s `float_roundtrip`).
pub fn to_pretty_json<T: Serialize>(value: &T) -> String {
    // The records here are plain structs of numbers, strings and vectors: serialising them to
    // a String cannot fail (serde_json only fails on non-string map keys or a failing
    // Serialize impl, neither of which exists here).
    let mut text = serde_json::to_string_pretty(value).expect("plain records always serialise");
    text.push('\n');
    text
}

fn read(path: &Path) -> Result<String, FileError> {
    std::fs::read_to_string(path).map_err(|source| FileError::Io {
        path: path.to_owned(),
        source,
    })
}

fn write(path: &Path, text: &str) -> Result<(), FileError> {
    std::fs::write(path, text).map_err(|source| FileError::Io {
        path: path.to_owned(),
        source,
    })
}

fn parse_json(text: &str, path: &Path) -> Result<Value, FileError> {
    serde_json::from_str(text).map_err(|e| FileError::Syntax {
        path: path.to_owned(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })
}

/// Checks `format` and `version` first, so that a file of another kind or version gets that
/// error rather than a confusing one about its fields.
fn check_header(
    value: &Value,
    path: &Path,
    expected: &'static str,
    supported: std::ops::RangeInclusive<u32>,
) -> Result<(), FileError> {
    let top = |field: &str, problem| FileError::Field {
        path: path.to_owned(),
        location: Location::section(Section::Top),
        field: field.to_owned(),
        problem,
    };
    let format = value
        .get("format")
        .ok_or_else(|| top("format", FieldProblem::Malformed("missing".into())))?;
    let format = format
        .as_str()
        .ok_or_else(|| top("format", FieldProblem::Malformed("not a string".into())))?;
    if format != expected {
        return Err(FileError::WrongFormat {
            path: path.to_owned(),
            found: format.to_owned(),
            expected,
        });
    }
    let version = value
        .get("version")
        .ok_or_else(|| top("version", FieldProblem::Malformed("missing".into())))?;
    let version = version.as_u64().ok_or_else(|| {
        top(
            "version",
            FieldProblem::Malformed("not a non-negative integer".into()),
        )
    })?;
    if !(u64::from(*supported.start())..=u64::from(*supported.end())).contains(&version) {
        return Err(FileError::UnsupportedVersion {
            path: path.to_owned(),
            found: version,
            supported: *supported.end(),
        });
    }
    Ok(())
}

/// Deserialises a typed record, turning serde's error into one that names the field (and where
/// `locate` can tell, the section and the position).
fn deserialize<T: DeserializeOwned>(
    value: &Value,
    path: &Path,
    locate: fn(&Value, &[String]) -> (Location, String),
) -> Result<T, FileError> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let segments: Vec<String> = e
            .path()
            .iter()
            .filter_map(|segment| match segment {
                serde_path_to_error::Segment::Seq { index } => Some(index.to_string()),
                serde_path_to_error::Segment::Map { key } => Some(key.clone()),
                serde_path_to_error::Segment::Enum { variant } => Some(variant.clone()),
                serde_path_to_error::Segment::Unknown => None,
            })
            .collect();
        let pointer: String = segments.iter().map(|s| format!("/{s}")).collect();
        let problem = if value.pointer(&pointer).is_some_and(Value::is_null) {
            FieldProblem::NotFinite
        } else {
            FieldProblem::Malformed(e.inner().to_string())
        };
        let (location, field) = locate(value, &segments);
        FileError::Field {
            path: PathBuf::from(path),
            location,
            field,
            problem,
        }
    })
}

/// Splits a dataset's path of keys and indices into the section/position and the field inside it.
fn locate_in_dataset(value: &Value, segments: &[String]) -> (Location, String) {
    let rest = |from: usize| {
        let field = segments.get(from..).unwrap_or_default().join(".");
        if field.is_empty() {
            "(record)".to_owned()
        } else {
            field
        }
    };
    let section = |key: &str| match key {
        "sensor" => Some(Section::Sensor),
        "accuracies" => Some(Section::Accuracies),
        "default_pose" => Some(Section::DefaultPose),
        "imaging" => Some(Section::Imaging),
        "inclinometer" => Some(Section::Inclinometer),
        "verification" => Some(Section::Verification),
        _ => None,
    };
    match segments {
        [runs, run, index, ..] if runs.as_str() == "runs" && section(run).is_some() => {
            let section = section(run).unwrap_or(Section::Top);
            let Ok(index) = index.parse::<usize>() else {
                return (Location::section(section), rest(2));
            };
            let id = value
                .pointer(&format!("/runs/{run}/{index}/id"))
                .and_then(Value::as_u64)
                .and_then(|id| u32::try_from(id).ok());
            (Location::position(section, index, id), rest(3))
        }
        [key, ..] if section(key).is_some() => (
            Location::section(section(key).unwrap_or(Section::Top)),
            rest(1),
        ),
        _ => (Location::section(Section::Top), rest(0)),
    }
}
