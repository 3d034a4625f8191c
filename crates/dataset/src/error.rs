//! What can be wrong with a dataset file, and where.

use std::fmt;
use std::path::PathBuf;

/// The part of a dataset a problem is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    /// The top-level fields (`format`, `version`, …).
    Top,
    /// The sensor's nominal design.
    Sensor,
    /// The stated accuracies.
    Accuracies,
    /// The default-pose record.
    DefaultPose,
    /// The imaging sweep.
    Imaging,
    /// The inclinometer sweep.
    Inclinometer,
    /// The verification positions.
    Verification,
    /// A truth file's per-position records or parameters.
    Truth,
}

impl Section {
    /// The section's key in the file.
    pub fn key(self) -> &'static str {
        match self {
            Section::Top => "top level",
            Section::Sensor => "sensor",
            Section::Accuracies => "accuracies",
            Section::DefaultPose => "default_pose",
            Section::Imaging => "imaging",
            Section::Inclinometer => "inclinometer",
            Section::Verification => "verification",
            Section::Truth => "truth",
        }
    }
}

/// Where in a file a problem is: a section and, inside a run, the position's index (0-based,
/// in file order) and its id when it could be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Location {
    /// The section.
    pub section: Section,
    /// The position's index in its run.
    pub index: Option<usize>,
    /// The position's id.
    pub id: Option<u32>,
}

impl Location {
    /// A whole section.
    pub fn section(section: Section) -> Self {
        Self {
            section,
            index: None,
            id: None,
        }
    }

    /// A position of a run.
    pub fn position(section: Section, index: usize, id: Option<u32>) -> Self {
        Self {
            section,
            index: Some(index),
            id,
        }
    }
}

impl Location {
    /// `"{self}: "`, or nothing for the top level (whose fields' paths say where they are).
    fn prefix(&self) -> String {
        if *self == Location::section(Section::Top) {
            String::new()
        } else {
            format!("{self}: ")
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.index, self.id) {
            (Some(index), Some(id)) => {
                write!(f, "{} position #{index} (id {id})", self.section.key())
            }
            (Some(index), None) => write!(f, "{} position #{index}", self.section.key()),
            _ => f.write_str(self.section.key()),
        }
    }
}

/// What is wrong with one field.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldProblem {
    /// The field is missing, unknown or of the wrong type (serde's message says which).
    Malformed(String),
    /// The field is `null`: a NaN or an infinity written by another tool (JSON has no NaN).
    NotFinite,
    /// The value is outside the physically meaningful interval.
    OutOfInterval {
        /// The value found.
        value: f64,
        /// The interval allowed, in words (e.g. `[0, 360)`).
        allowed: &'static str,
    },
    /// The spot's centroid is not on the sensor: a wrong unit, a mirrored axis or a
    /// mis-transcribed value.
    SpotOutsideImage {
        /// Column found, px.
        u_px: f64,
        /// Row found, px.
        v_px: f64,
        /// Sensor width, px.
        width_px: u32,
        /// Sensor height, px.
        height_px: u32,
    },
    /// An inclinometer reading beyond the instrument's range that is not flagged out of range:
    /// the instrument cannot have produced it.
    InclinometerBeyondRange {
        /// The reading, degrees.
        value_deg: f64,
        /// The stated range ±, degrees.
        range_deg: f64,
    },
    /// A matrix that is not a proper rotation (not orthonormal to 1e-6, or a reflection).
    NotARotation,
    /// The default pose was not commanded to α = β = γ = 0.
    NotDefaultPose,
    /// An image reference that cannot be used (bad bit depth, extension or path).
    BadImageRef(&'static str),
    /// The referenced image file does not exist.
    ImageMissing(PathBuf),
    /// A value the file's type refuses, with the reason (each format documents its limits).
    Invalid(String),
}

impl fmt::Display for FieldProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FieldProblem::Malformed(message) => f.write_str(message),
            FieldProblem::NotFinite => f.write_str("is null (NaN or infinite?)"),
            FieldProblem::OutOfInterval { value, allowed } => {
                write!(f, "value {value} outside {allowed}")
            }
            FieldProblem::SpotOutsideImage {
                u_px,
                v_px,
                width_px,
                height_px,
            } => write!(
                f,
                "spot ({u_px}, {v_px}) px is outside the {width_px} × {height_px} image"
            ),
            FieldProblem::InclinometerBeyondRange {
                value_deg,
                range_deg,
            } => write!(
                f,
                "reading {value_deg}° beyond the range ±{range_deg}° but not flagged out_of_range"
            ),
            FieldProblem::NotARotation => f.write_str("is not a proper rotation matrix"),
            FieldProblem::NotDefaultPose => {
                f.write_str("the default pose must be commanded to 0, 0, 0")
            }
            FieldProblem::BadImageRef(why) => f.write_str(why),
            FieldProblem::ImageMissing(path) => {
                write!(f, "image file {} not found", path.display())
            }
            FieldProblem::Invalid(why) => f.write_str(why),
        }
    }
}

/// Why a file could not be read or written: every file format of tscal reports through this one
/// type, naming the file and the line, field or position.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be read or written (missing, permissions, disk full).
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file is not JSON (truncated, or not a dataset at all).
    #[error("{}: line {line}, column {column}: {message}", path.display())]
    Syntax {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// The `format` field names another kind of file.
    #[error("{}: format is {found:?}, expected {expected:?}", path.display())]
    WrongFormat {
        /// The file.
        path: PathBuf,
        /// The format found.
        found: String,
        /// The format expected.
        expected: &'static str,
    },
    /// The file was written by a newer or older version of the format.
    #[error("{}: version {found} is not supported (this build reads version {supported})", path.display())]
    UnsupportedVersion {
        /// The file.
        path: PathBuf,
        /// The version found.
        found: u64,
        /// The version supported.
        supported: u32,
    },
    /// One field is missing, malformed or physically impossible.
    #[error("{}: {}field `{field}`: {problem}", path.display(), location.prefix())]
    Field {
        /// The file.
        path: PathBuf,
        /// Where.
        location: Location,
        /// The field's path inside the location (`station.hz_deg`).
        field: String,
        /// What is wrong.
        problem: FieldProblem,
    },
    /// Two positions of one run share an id.
    #[error("{}: {section} positions #{first_index} and #{second_index} share id {id}", path.display(), section = section.key())]
    DuplicateId {
        /// The file.
        path: PathBuf,
        /// The run.
        section: Section,
        /// The id.
        id: u32,
        /// Index of the first position.
        first_index: usize,
        /// Index of the second position.
        second_index: usize,
    },
    /// Two positions of one run were commanded to the same angles: a repeated or mis-logged
    /// position that would be counted twice.
    #[error("{}: {section} positions #{first_index} (id {first_id}) and #{second_index} (id {second_id}) have the same commanded angles", path.display(), section = section.key())]
    DuplicatePosition {
        /// The file.
        path: PathBuf,
        /// The run.
        section: Section,
        /// Index of the first position.
        first_index: usize,
        /// Id of the first position.
        first_id: u32,
        /// Index of the second position.
        second_index: usize,
        /// Id of the second position.
        second_id: u32,
    },
}

impl FileError {
    /// A value of a top-level field (`field` is its path, `runs.imaging[3].alpha_deg`) that the
    /// file's type refuses, and why.
    pub fn invalid(
        path: &std::path::Path,
        field: impl Into<String>,
        why: impl Into<String>,
    ) -> Self {
        FileError::Field {
            path: path.to_owned(),
            location: Location::section(Section::Top),
            field: field.into(),
            problem: FieldProblem::Invalid(why.into()),
        }
    }
}
