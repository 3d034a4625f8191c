//! A recording as a sensor dataset (`tscal_dataset::SensorDataset`), and [`load_any`], which
//! reads either a recording or a JSON dataset, so the calibration and the verification take
//! both.

use std::path::{Path, PathBuf};

use tscal_dataset::{FileError, SensorDataset};

use super::plan::RunKind;
use super::recording::{RecordingError, Recovered, read_recording};
use super::scan::MAGIC;

/// Why a run file cannot be loaded as a dataset.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// A JSON dataset that does not load (its error names the file, position and field).
    #[error(transparent)]
    Dataset(#[from] FileError),
    /// A recording that cannot be read.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The recording has no default-pose record: it was cut off before its first position.
    #[error(
        "{path}: the recording holds no position (it stopped before the default pose was measured)"
    )]
    NoDefaultPose {
        /// The file.
        path: PathBuf,
    },
    /// A damaged or incomplete recording whose intact positions do not make a dataset (a
    /// sweep is empty, the default pose is missing).
    #[error("{path}: {shortfall}; the positions read do not make a dataset: {source}")]
    Incomplete {
        /// The file.
        path: PathBuf,
        /// What was read and what was not ([`Recovered::shortfall`]).
        shortfall: String,
        /// Why the positions read are not a dataset.
        #[source]
        source: Box<LoadError>,
    },
    /// The file could not be opened to look at its first bytes.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

/// The dataset a recording holds: the plan's sensor design and accuracies and every
/// completed position in its run. A cut-off recording gives the positions before the cut; it
/// is validated like a JSON dataset (`docs/dataset.md`).
pub fn dataset_of_recording(
    recovered: &Recovered,
    path: &Path,
) -> Result<SensorDataset, LoadError> {
    let mut positions = recovered.positions.iter();
    let default_pose = positions
        .find(|p| p.run == RunKind::Default)
        .ok_or_else(|| LoadError::NoDefaultPose {
            path: path.to_owned(),
        })?;
    let plan = &recovered.plan;
    let mut dataset = SensorDataset::new(
        plan.sensor.clone(),
        plan.accuracies,
        default_pose.position.clone(),
    );
    dataset.source = Some(match recovered.instruments.get("station") {
        Some(station) => format!("tscal acquire ({station})"),
        None => "tscal acquire".to_owned(),
    });
    for p in &recovered.positions {
        let run = match p.run {
            RunKind::Default => continue,
            RunKind::Imaging => &mut dataset.runs.imaging,
            RunKind::Inclinometer => &mut dataset.runs.inclinometer,
            RunKind::Verification => &mut dataset.runs.verification,
        };
        run.push(p.position.clone());
    }
    // The dataset crate validates on parsing; its JSON form is the one place the checks run.
    let json = tscal_dataset::to_pretty_json(&dataset);
    Ok(tscal_dataset::parse_sensor_dataset(&json, path)?)
}

/// A run file's dataset, and what a recording's dataset lacks.
#[derive(Debug, Clone)]
pub struct LoadedRunFile {
    /// The dataset (of a recording: its intact positions).
    pub dataset: SensorDataset,
    /// For a recording that is damaged, cut off or stopped before its end: what was read and
    /// what was not ([`Recovered::shortfall`]). `None` for a JSON dataset or a complete
    /// recording.
    pub shortfall: Option<String>,
}

/// Loads a run from either kind of file, as [`load_any`] does, and says what a damaged or
/// incomplete recording lacks.
pub fn load_run_file(path: &Path) -> Result<LoadedRunFile, LoadError> {
    if is_recording(path)? {
        let recovered = read_recording(path)?;
        let shortfall = recovered.shortfall(path);
        let dataset =
            dataset_of_recording(&recovered, path).map_err(|source| match &shortfall {
                Some(shortfall) => LoadError::Incomplete {
                    path: path.to_owned(),
                    shortfall: shortfall.clone(),
                    source: Box::new(source),
                },
                None => source,
            })?;
        Ok(LoadedRunFile { dataset, shortfall })
    } else {
        Ok(LoadedRunFile {
            dataset: tscal_dataset::load_sensor_dataset(path)?,
            shortfall: None,
        })
    }
}

/// Loads a run from either kind of file: an MCAP recording of `tscal acquire` (recognised by
/// its magic bytes, whatever its extension) or a JSON sensor dataset. A damaged or incomplete
/// recording gives its intact positions ([`load_run_file`] says what is missing).
pub fn load_any(path: &Path) -> Result<SensorDataset, LoadError> {
    load_run_file(path).map(|loaded| loaded.dataset)
}

/// Whether the file starts with the MCAP magic.
fn is_recording(path: &Path) -> Result<bool, LoadError> {
    use std::io::Read;
    let mut head = [0u8; 8];
    let read = std::fs::File::open(path)
        .and_then(|mut f| {
            let mut n = 0;
            while n < head.len() {
                match f.read(&mut head[n..])? {
                    0 => break,
                    k => n += k,
                }
            }
            Ok(n)
        })
        .map_err(|source| LoadError::Io {
            path: path.to_owned(),
            source,
        })?;
    Ok(head[..read] == MAGIC[..])
}
