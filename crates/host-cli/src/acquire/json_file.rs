//! The acquisition's own JSON files — plans (`tscal-acquire-plan`) and instruments
//! configurations (`tscal-instruments`): read, parsed with the path of the field serde stopped
//! at, their `format` and `version` checked, and their values checked by the file's type.

use std::path::Path;

use serde::de::DeserializeOwned;

/// Why a plan or an instruments configuration cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be read.
    #[error("{path}: cannot read the file: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not such a file: JSON syntax, or a missing, unknown or mistyped field.
    #[error("{path}: field `{field}`: {source}")]
    Json {
        /// The file.
        path: String,
        /// Where serde stopped (`table.dialect.zaber.axes[1].device`; `.` for the whole file).
        field: String,
        /// What serde found, with line and column.
        #[source]
        source: serde_json::Error,
    },
    /// `format` or `version` is not the one expected.
    #[error(
        "{path}: format `{format}` version {version}, expected `{expected_format}` version {expected_version}"
    )]
    Header {
        /// The file.
        path: String,
        /// The file's format.
        format: String,
        /// The file's version.
        version: u32,
        /// The format expected.
        expected_format: &'static str,
        /// The version expected.
        expected_version: u32,
    },
    /// A value is out of its range (each file type says which).
    #[error("{path}: field `{field}`: {why}")]
    Value {
        /// The file.
        path: String,
        /// The field (`runs.imaging[3].alpha_deg`, `inclinometer.baud`).
        field: String,
        /// What is wrong.
        why: &'static str,
    },
}

/// A file type with a `format` name and a `version`, and checks of its own.
pub trait VersionedFile: DeserializeOwned {
    /// The `format` it must have.
    const FORMAT: &'static str;
    /// The `version` it must have.
    const VERSION: u32;
    /// Its `format` and `version`.
    fn header(&self) -> (&str, u32);
    /// Checks the values; `name` names the file in errors.
    fn check(&self, name: &str) -> Result<(), FileError>;

    /// Parses and checks `text`; `name` only names it in errors.
    fn parse(text: &str, name: &str) -> Result<Self, FileError> {
        let mut deserializer = serde_json::Deserializer::from_str(text);
        let file: Self =
            serde_path_to_error::deserialize(&mut deserializer).map_err(|e| FileError::Json {
                path: name.to_owned(),
                field: e.path().to_string(),
                source: e.into_inner(),
            })?;
        let (format, version) = file.header();
        if format != Self::FORMAT || version != Self::VERSION {
            return Err(FileError::Header {
                path: name.to_owned(),
                format: format.to_owned(),
                version,
                expected_format: Self::FORMAT,
                expected_version: Self::VERSION,
            });
        }
        file.check(name)?;
        Ok(file)
    }

    /// Reads, parses and checks a file.
    fn load(path: &Path) -> Result<Self, FileError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| FileError::Io {
            path: name.clone(),
            source,
        })?;
        Self::parse(&text, &name)
    }
}
